cmake_minimum_required(VERSION 3.16)
project(cavla_common VERSION 0.1.0 LANGUAGES CXX)

include(cmake/CavlaTargetDefaults.cmake)
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH_USE_LINK_PATH ON)

find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS CXX)

cavla_add_library(cavla_common
  src/config.cpp
  src/episode.cpp
  src/json.cpp
  src/logging.cpp
  src/interpolation.cpp
  src/placement.cpp
  src/rotation.cpp
  src/task.cpp
  src/types.cpp)
target_link_libraries(cavla_common
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json spdlog::spdlog
  PRIVATE yaml-cpp ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
# HDF5's include directories are private: no HDF5 type appears in a public header (pimpl).
target_include_directories(cavla_common SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(cavla_common PRIVATE ${HDF5_DEFINITIONS})

cavla_add_examples(cavla_common 01_parse_task 02_write_synthetic_episode)

include(CTest)
if(BUILD_TESTING)
  cavla_add_tests(cavla_common_tests LINK cavla_common ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES}
    SOURCES test/test_config.cpp test/test_episode.cpp test/test_placement.cpp test/test_task.cpp test/test_types.cpp)
  target_include_directories(cavla_common_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
endif()

if(CAVLA_BUILD_EXAMPLES)
  install(TARGETS cavla_common_02_write_synthetic_episode RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
cavla_install_library(cavla_common DEPENDENCIES Eigen3 nlohmann_json spdlog
  EXTRA_CONFIG "include(\"\${CMAKE_CURRENT_LIST_DIR}/CavlaTargetDefaults.cmake\")")
install(FILES cmake/CavlaTargetDefaults.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cavla_common)
