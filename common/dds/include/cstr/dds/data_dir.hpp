#pragma once
// Where the project's data files (QoS profiles, the HMI's page) are at run time, found from the
// executable's own path: <dir of the executable>/../share/cstr. The build copies them to
// build/share/cstr next to build/bin, `cmake --install` puts them in <prefix>/share/cstr next to
// <prefix>/bin, so no source-tree path is compiled in and a moved tree still finds its files.
#include <filesystem>

namespace cstr::dds {

/// <executable's directory>/../share/cstr (from /proc/self/exe); empty if that cannot be read.
std::filesystem::path dataDir();

}  // namespace cstr::dds
