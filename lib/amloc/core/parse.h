// Strict text parsing helpers used by every text reader and the CLI. Each
// throws InputError(source, record, field, ...) on anything but a complete,
// finite number.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace amloc {

// Location of a value for error messages.
struct ParseContext {
  std::string source;  // file path or option name
  std::string record;  // e.g. "line 12"
};

double ParseDouble(std::string_view text, const ParseContext& ctx,
                   const std::string& field);
int64_t ParseInt(std::string_view text, const ParseContext& ctx,
                 const std::string& field);
uint64_t ParseUint(std::string_view text, const ParseContext& ctx,
                   const std::string& field);

// Splits on any run of whitespace (spaces, tabs, CR).
std::vector<std::string_view> SplitWhitespace(std::string_view line);
// Splits on a single-character delimiter, keeping empty fields, trimming
// surrounding whitespace of each field.
std::vector<std::string_view> SplitDelimited(std::string_view line, char delim);
std::string_view Trim(std::string_view s);

}  // namespace amloc
