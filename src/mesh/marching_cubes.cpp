// Placeholder until the mesh path lands (issue 7).
namespace isospline::mesh {}
