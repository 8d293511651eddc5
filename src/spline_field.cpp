// Placeholder so the core library links until the spline core lands (issue 4).
#include "isospline/spline_field.h"
