#pragma once
// fathom's modules: the shared objects that core loads with dlopen on first use, so that a
// process pays for a heavy library only when it needs it (image_oiio_module.cpp: OpenImageIO;
// volume_itk.cpp: ITK and GDCM).
#include <string>

namespace fathom::detail {

/// dlopens module `file` (RTLD_NOW | RTLD_LOCAL; never closed) from $FATHOM_MODULE_DIR alone
/// when it is set, else from beside the executable, then from the build folder the modules
/// were built in. Returns the first that loads and has every symbol of `symbols` (a
/// null-terminated list), writing their addresses to `addresses`; null when none does, with
/// `tried` listing the folders looked in and `failure` what went wrong (" (reason)", or "").
void* open_module(const char* file, const char* const* symbols, void** addresses,
                  std::string& tried, std::string& failure);

}  // namespace fathom::detail
