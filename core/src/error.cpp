#include <fathom/core/error.h>

#include <cstdlib>

namespace fathom {

const char* error_code_name(ErrorCode code) {
    switch (code) {
    case ErrorCode::InvalidArgument: return "invalid-argument";
    case ErrorCode::CorruptData: return "corrupt-data";
    case ErrorCode::Unsupported: return "unsupported";
    case ErrorCode::OutOfBudget: return "out-of-budget";
    case ErrorCode::Io: return "io";
    }
    return "unknown";
}

namespace detail {
void check_failed(const char* file, int line, const std::string& what) {
    std::fprintf(stderr, "fathom: internal check failed at %s:%d: %s\n", file, line,
                 what.c_str());
    std::abort();
}
}  // namespace detail

}  // namespace fathom
