#pragma once
/// Temporary files that a stopped command must not leave behind: Ctrl-C or `kill` during a
/// full-body pack or render would otherwise leave its temporary .fvb (hundreds of MB) in TMPDIR.
#include <string>

namespace fathom {

/// While it lives, `path` is removed should the process be stopped by SIGINT, SIGTERM or SIGHUP
/// (once install_temp_file_cleanup has run). Its owner still removes the file on every other
/// path. At most 64 at once; past that a path goes unregistered. A `folder` holds plain files
/// only (such as the unwrapped slices of a gzip-wrapped DICOM series): the handler removes
/// them, then the folder.
class TempFileRegistration {
  public:
    explicit TempFileRegistration(const std::string& path, bool folder = false);
    ~TempFileRegistration();
    TempFileRegistration(const TempFileRegistration&) = delete;
    TempFileRegistration& operator=(const TempFileRegistration&) = delete;

  private:
    int m_slot = -1;
};

/// Handlers for SIGINT, SIGTERM, SIGHUP and SIGABRT (those not ignored, as a background job's
/// SIGINT is) that remove every registered file, then end the process as the signal would have
/// (the same exit status). The CLI calls it once at start.
void install_temp_file_cleanup();

}  // namespace fathom
