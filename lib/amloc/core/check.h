// THROW_CHECK-style assertions: a failed check throws amloc::InternalError
// with the file, line, condition and (for binary checks) both values. They are
// for broken invariants and programmer errors, never for bad user input
// (throw amloc::InputError for that).
#pragma once

#include <sstream>
#include <string>

#include "amloc/core/error.h"

namespace amloc::internal {

[[noreturn]] inline void ThrowCheckFailure(const char* file, int line,
                                           const std::string& what) {
  std::ostringstream s;
  s << file << ":" << line << ": check failed: " << what;
  throw InternalError(s.str());
}

template <typename A, typename B>
std::string BinaryCheckMessage(const char* expr, const A& a, const B& b) {
  std::ostringstream s;
  s << expr << " (" << a << " vs. " << b << ")";
  return s.str();
}

}  // namespace amloc::internal

#define THROW_CHECK(cond)                                                   \
  do {                                                                      \
    if (!(cond)) ::amloc::internal::ThrowCheckFailure(__FILE__, __LINE__, #cond); \
  } while (0)

#define THROW_CHECK_MSG(cond, msg)                                          \
  do {                                                                      \
    if (!(cond)) {                                                          \
      std::ostringstream amloc_check_s_;                                    \
      amloc_check_s_ << #cond << ": " << msg;                               \
      ::amloc::internal::ThrowCheckFailure(__FILE__, __LINE__,              \
                                           amloc_check_s_.str());           \
    }                                                                       \
  } while (0)

#define AMLOC_INTERNAL_CHECK_OP(a, b, op)                                   \
  do {                                                                      \
    const auto& amloc_a_ = (a);                                             \
    const auto& amloc_b_ = (b);                                             \
    if (!(amloc_a_ op amloc_b_))                                            \
      ::amloc::internal::ThrowCheckFailure(                                 \
          __FILE__, __LINE__,                                               \
          ::amloc::internal::BinaryCheckMessage(#a " " #op " " #b, amloc_a_, \
                                                amloc_b_));                 \
  } while (0)

#define THROW_CHECK_EQ(a, b) AMLOC_INTERNAL_CHECK_OP(a, b, ==)
#define THROW_CHECK_NE(a, b) AMLOC_INTERNAL_CHECK_OP(a, b, !=)
#define THROW_CHECK_LT(a, b) AMLOC_INTERNAL_CHECK_OP(a, b, <)
#define THROW_CHECK_LE(a, b) AMLOC_INTERNAL_CHECK_OP(a, b, <=)
#define THROW_CHECK_GT(a, b) AMLOC_INTERNAL_CHECK_OP(a, b, >)
#define THROW_CHECK_GE(a, b) AMLOC_INTERNAL_CHECK_OP(a, b, >=)
