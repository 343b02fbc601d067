#pragma once
/// fathom's one error type at every library boundary (STYLE.md item 7).
/// Libraries throw fathom::Error; the CLI converts it to a message and an exit code.
#include <cstdio>
#include <stdexcept>
#include <string>
#include <utility>

namespace fathom {

/// What went wrong, in terms a caller can act on.
enum class ErrorCode {
    InvalidArgument,  ///< the caller asked for something meaningless (usage error)
    CorruptData,      ///< an input file is truncated, malformed or hostile
    Unsupported,      ///< a valid input that fathom does not handle
    OutOfBudget,      ///< a memory budget too small for the request
    Io,               ///< the operating system refused a read or write
};

/// Short lowercase name of a code, for messages and JSON.
const char* error_code_name(ErrorCode code);

/// The exception every fathom library throws. The message names the file, the field and
/// what to do about it.
class Error : public std::runtime_error {
  public:
    Error(ErrorCode code, std::string message)
        : std::runtime_error(std::move(message)), m_code(code) {}
    ErrorCode code() const { return m_code; }

  private:
    ErrorCode m_code;
};

namespace detail {
template <class... Args>
std::string format(const char* fmt, Args&&... args) {
    if constexpr (sizeof...(Args) == 0) {
        return fmt;
    } else {
        int n = std::snprintf(nullptr, 0, fmt, args...);
        std::string s(n > 0 ? size_t(n) : 0, '\0');
        std::snprintf(s.data(), s.size() + 1, fmt, args...);
        return s;
    }
}
[[noreturn]] void check_failed(const char* file, int line, const std::string& what);
}  // namespace detail

}  // namespace fathom

/// Throw fathom::Error(code, printf-style message) when cond holds.
#define FATHOM_THROW_IF(cond, code, ...)                                                       \
    do {                                                                                       \
        if (cond) throw ::fathom::Error(::fathom::ErrorCode::code,                             \
                                        ::fathom::detail::format(__VA_ARGS__));                \
    } while (0)

/// Throw fathom::Error(code, printf-style message).
#define FATHOM_THROW(code, ...)                                                                \
    throw ::fathom::Error(::fathom::ErrorCode::code, ::fathom::detail::format(__VA_ARGS__))

/// Internal invariant; prints the operands and aborts. Always on.
#define FATHOM_CHECK(cond)                                                                     \
    do {                                                                                       \
        if (!(cond)) ::fathom::detail::check_failed(__FILE__, __LINE__, #cond);                \
    } while (0)
#define FATHOM_CHECK_EQ(a, b)                                                                  \
    do {                                                                                       \
        auto&& fathom_a_ = (a);                                                                \
        auto&& fathom_b_ = (b);                                                                \
        if (!(fathom_a_ == fathom_b_))                                                         \
            ::fathom::detail::check_failed(                                                    \
                __FILE__, __LINE__,                                                            \
                std::string(#a " == " #b " (") + std::to_string(fathom_a_) + " vs " +          \
                    std::to_string(fathom_b_) + ")");                                          \
    } while (0)
#ifdef NDEBUG
#define FATHOM_DCHECK(cond) ((void)0)
#else
#define FATHOM_DCHECK(cond) FATHOM_CHECK(cond)
#endif
