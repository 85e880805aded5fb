// Markov chain integrators in primary sample space: pssmlt (Kelemen et al. 2002; multiplexed, Hachisuka et al. 2014).

#include "speculum/scene/plugins.h"

namespace speculum {

std::vector<PluginEntry> pssmlt_plugins() { return {}; }

} // namespace speculum
