// Scene-file plugins of this family (see scene/plugins.h).
#include "speculum/scene/plugins.h"

namespace speculum {

std::vector<PluginEntry> texture_plugins() { return {}; }

} // namespace speculum
