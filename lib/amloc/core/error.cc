#include "amloc/core/error.h"

namespace amloc {
namespace {

std::string Format(const std::string& source, const std::string& record,
                   const std::string& field, const std::string& message) {
  std::string out;
  if (!source.empty()) out += source + ": ";
  if (!record.empty()) out += record + ": ";
  if (!field.empty()) out += "field '" + field + "': ";
  out += message;
  return out;
}

}  // namespace

InputError::InputError(std::string source, std::string record, std::string field,
                       std::string message)
    : std::runtime_error(Format(source, record, field, message)),
      source_(std::move(source)),
      record_(std::move(record)),
      field_(std::move(field)),
      message_(std::move(message)) {}

InputError InputError::WithSource(const std::string& source) const {
  return InputError(source, record_, field_, message_);
}

}  // namespace amloc
