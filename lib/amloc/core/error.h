// Error types.
//
// * InputError: bad user input (a file, a command-line value). It carries the
//   source (file path or option name), the record (line number, record index
//   or byte offset, as text) and the field, so the CLI can print one clear
//   line: "<source>: <record>: field '<field>': <message>".
// * InternalError: a broken invariant or programmer error (THROW_CHECK).
// * NotFoundError: a lookup by id that failed; an InputError so that a
//   dangling id in a file reports like any other bad input.
#pragma once

#include <stdexcept>
#include <string>

namespace amloc {

class InputError : public std::runtime_error {
 public:
  InputError(std::string source, std::string record, std::string field,
             std::string message);
  const std::string& source() const { return source_; }
  const std::string& record() const { return record_; }
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }

  // A copy with the source replaced (e.g. a reader that parsed a stream adds
  // the path once it knows it).
  InputError WithSource(const std::string& source) const;

 private:
  std::string source_, record_, field_, message_;
};

class NotFoundError : public InputError {
 public:
  using InputError::InputError;
};

class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

}  // namespace amloc
