// Placeholder until the ITK-backed readers land (issue 3).
namespace isospline::itkio {}
