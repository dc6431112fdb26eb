// Temporary: the analysis library is being written (issue 4).
namespace gg::analysis {}
