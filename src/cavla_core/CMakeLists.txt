cmake_minimum_required(VERSION 3.16)
project(cavla_core VERSION 0.1.0 LANGUAGES CXX)

find_package(cavla_common REQUIRED)
find_package(cavla_depth REQUIRED)
find_package(cavla_depth_encoder REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Torch REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

# Three libtorch translation units (model, training, policy) share one precompiled header (each
# takes about 25 s and 1.3 GB without it); narratives and configs need no libtorch.
cavla_add_library(cavla_core
  src/narrative.cpp src/llm.cpp src/policy_config.cpp
  src/model.cpp src/training.cpp src/policy.cpp)
target_link_libraries(cavla_core
  PUBLIC cavla_common::cavla_common cavla_depth::cavla_depth Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE cavla_depth_encoder::cavla_depth_encoder ${TORCH_LIBRARIES} yaml-cpp PkgConfig::HTTPLIB)
target_precompile_headers(cavla_core PRIVATE <torch/torch.h> <torch/script.h>)
set_source_files_properties(src/narrative.cpp src/llm.cpp src/policy_config.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)

cavla_add_examples(cavla_core 01_narrate_an_instruction)

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_core_narrative_tests LINK cavla_core PkgConfig::HTTPLIB SOURCES test/test_narrative.cpp)
  # The model's tests include libtorch headers: one unit, with its own precompiled header.
  cavla_add_tests(cavla_core_model_tests LINK cavla_core cavla_depth_encoder::cavla_depth_encoder ${TORCH_LIBRARIES}
    SOURCES test/test_model.cpp)
  target_precompile_headers(cavla_core_model_tests PRIVATE <torch/torch.h> <torch/script.h>)
  cavla_add_tests(cavla_core_slow_tests LINK cavla_core SOURCES test/test_training_slow.cpp LABELS slow)
endif()

cavla_install_library(cavla_core DEPENDENCIES cavla_common cavla_depth Eigen3 nlohmann_json)
