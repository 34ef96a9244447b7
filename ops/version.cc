// library_version(): an exported symbol every binary calls so liblimoe_ops stays in DT_NEEDED.
#include "ops/version.h"

namespace limoe::ops {

std::string library_version() { return LIMOE_VERSION_STRING; }

}  // namespace limoe::ops
