// Markov chain integrators over path space: mlt (Veach & Guibas 1997) and erpt (Cline et al. 2005).

#include "speculum/scene/plugins.h"

namespace speculum {

std::vector<PluginEntry> path_mcmc_plugins() { return {}; }

} // namespace speculum
