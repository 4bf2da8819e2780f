#pragma once
// One fuzz target per parser. Each file defines its entry with TOONSTAGE_FUZZ_TARGET(name):
// under libFuzzer (TOONSTAGE_FUZZ) it is LLVMFuzzerTestOneInput; in the gcc regression test
// (tests/fuzz/regression_test.cpp) it is toonstage_fuzz_<name>, so every stored input replays
// through the same code in the normal unit suite.
//
// Contract of a target: the parser may reject the input only with the error type it documents
// (ParseError, ConfigError, a DecodeError value...), and what it accepts must satisfy the
// properties the target checks. Anything else escapes as an exception (libFuzzer: a crash with
// the exception's message; regression test: a failure naming the input file).
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#ifdef TOONSTAGE_FUZZ_REGRESSION
#define TOONSTAGE_FUZZ_TARGET(name) \
  extern "C" int toonstage_fuzz_##name(const std::uint8_t* data, std::size_t size)
#else
#define TOONSTAGE_FUZZ_TARGET(name) \
  extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
#endif

namespace toonstage::fuzz {

// A violated property: thrown, never caught by a target.
class PropertyViolation : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

inline void check(bool ok, const std::string& what) {
  if (!ok) throw PropertyViolation("fuzz property violated: " + what);
}

// Errors must say where: "NAME:LINE: ..." or "NAME: byte N: ...".
inline void check_located(const std::string& message, const std::string& name) {
  check(message.rfind(name, 0) == 0,
        "error message does not start with the input name: " + message);
}

}  // namespace toonstage::fuzz
