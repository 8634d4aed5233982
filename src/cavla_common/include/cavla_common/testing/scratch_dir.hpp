#pragma once
/// @file
/// Test support for the packages' GoogleTest suites (includes gtest; not for library code).

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <system_error>

namespace cavla::testing {

/// A fresh directory for one test under GoogleTest's temporary directory, named per process so
/// that concurrent test runs never share it. Removed when the test passes; kept when it fails, so
/// the outputs that made it fail can be looked at.
///
/// @code
///   const cavla::testing::ScratchDir scratch("cavla_run");
///   write_config(scratch.path / "deploy.yaml");
/// @endcode
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name)
      : path(std::filesystem::path(::testing::TempDir()) / (name + "_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  ~ScratchDir() {
    std::error_code ignored;  // a destructor must not throw; a leftover directory is harmless
    if (!::testing::Test::HasFailure()) std::filesystem::remove_all(path, ignored);
  }

  const std::filesystem::path path;  ///< the directory, which exists from construction on
};

}  // namespace cavla::testing
