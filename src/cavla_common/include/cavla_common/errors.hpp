#pragma once
/// @file errors.hpp
/// The exception hierarchy of cavla_common. Misuse and bad input throw one of these; expected
/// outcomes (a timeout, an infeasible problem) are returned as status values instead.

#include <stdexcept>
#include <string>

namespace cavla {

/// Base of every exception thrown by cavla_common.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A value is outside its documented domain (NaN intrinsic, non-unit quaternion, bad index).
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

/// A YAML config has an unknown key, a wrong type or an out-of-range value.
/// The message names the file, the key path and the value.
class ConfigError : public Error {
 public:
  using Error::Error;
};

/// A text format (BDDL, CSV) could not be parsed. The message names file, line and column.
class ParseError : public Error {
 public:
  ParseError(const std::string& file, int line, int column, const std::string& what)
      : Error(file + ":" + std::to_string(line) + ":" + std::to_string(column) + ": " + what),
        file_(file),
        line_(line),
        column_(column) {}

  const std::string& file() const { return file_; }
  int line() const { return line_; }      ///< 1-based
  int column() const { return column_; }  ///< 1-based

 private:
  std::string file_;
  int line_;
  int column_;
};

/// An HDF5 episode file is missing a key, has a wrong shape, or cannot be opened.
/// The message names the file, the demo and the key.
class EpisodeError : public Error {
 public:
  using Error::Error;
};

}  // namespace cavla
