#include "amloc/core/parse.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <string>

#include "amloc/core/error.h"

namespace amloc {

std::string_view Trim(std::string_view s) {
  const char* ws = " \t\r\n";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string_view::npos) return {};
  const size_t e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

double ParseDouble(std::string_view text, const ParseContext& ctx,
                   const std::string& field) {
  const std::string s(Trim(text));
  if (s.empty()) throw InputError(ctx.source, ctx.record, field, "expected a number, got nothing");
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size()) {
    throw InputError(ctx.source, ctx.record, field, "expected a number, got '" + s + "'");
  }
  if (!std::isfinite(v) || errno == ERANGE) {
    if (!std::isfinite(v) || std::abs(v) > 1.0) {
      throw InputError(ctx.source, ctx.record, field,
                       "expected a finite number, got '" + s + "'");
    }
  }
  return v;
}

int64_t ParseInt(std::string_view text, const ParseContext& ctx,
                 const std::string& field) {
  const std::string s(Trim(text));
  if (s.empty()) throw InputError(ctx.source, ctx.record, field, "expected an integer, got nothing");
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (end != s.c_str() + s.size() || errno == ERANGE) {
    throw InputError(ctx.source, ctx.record, field, "expected an integer, got '" + s + "'");
  }
  return v;
}

uint64_t ParseUint(std::string_view text, const ParseContext& ctx,
                   const std::string& field) {
  const std::string s(Trim(text));
  if (s.empty() || s[0] == '-' || s[0] == '+') {
    throw InputError(ctx.source, ctx.record, field,
                     "expected a non-negative integer, got '" + s + "'");
  }
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  if (end != s.c_str() + s.size() || errno == ERANGE) {
    throw InputError(ctx.source, ctx.record, field,
                     "expected a non-negative integer, got '" + s + "'");
  }
  return v;
}

std::vector<std::string_view> SplitWhitespace(std::string_view line) {
  std::vector<std::string_view> out;
  size_t i = 0;
  const size_t n = line.size();
  while (i < n) {
    while (i < n && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r' || line[i] == '\n')) ++i;
    if (i >= n) break;
    size_t j = i;
    while (j < n && !(line[j] == ' ' || line[j] == '\t' || line[j] == '\r' || line[j] == '\n')) ++j;
    out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

std::vector<std::string_view> SplitDelimited(std::string_view line, char delim) {
  std::vector<std::string_view> out;
  size_t start = 0;
  while (true) {
    const size_t pos = line.find(delim, start);
    if (pos == std::string_view::npos) {
      out.push_back(Trim(line.substr(start)));
      break;
    }
    out.push_back(Trim(line.substr(start, pos - start)));
    start = pos + 1;
  }
  return out;
}

}  // namespace amloc
