# Shared build settings for every cavla package, installed with cavla_common so that other
# packages get them from find_package(cavla_common). Flags are target-scoped only.
#
#   cavla_target_defaults(<target>)   C++17, -Wall -Wextra -Werror, optional sanitizers
#
# Options (set per build, e.g. by scripts/test.sh):
#   CAVLA_WERROR    treat warnings as errors (default ON)
#   CAVLA_SANITIZE  build with AddressSanitizer and UndefinedBehaviorSanitizer (default OFF)

option(CAVLA_WERROR "Treat warnings as errors in cavla targets" ON)
option(CAVLA_SANITIZE "Build cavla targets with ASan and UBSan" OFF)

function(cavla_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_17)
  set_target_properties(${target} PROPERTIES CXX_EXTENSIONS OFF POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  if(CAVLA_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(CAVLA_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
    # Under ASan, Eigen switches to its own aligned malloc (it does not trust ASan's
    # alignment). Template code shared with libraries built without ASan (KDL, OMPL) then
    # frees with plain free() what our code allocated that way. ASan's malloc is 16-byte
    # aligned on x86-64 (checked), so keep Eigen on plain malloc like the libraries.
    target_compile_definitions(${target} PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
  endif()
endfunction()

# cavla_install_library(<target> [DEPENDENCIES pkg...] [EXTRA_CONFIG code])
# Installs a package's library, its public headers (include/) and a <target>Config.cmake that
# finds the listed packages and exports <target>::<target>, so that every package installs the
# same way.
function(cavla_install_library target)
  cmake_parse_arguments(ARG "" "EXTRA_CONFIG" "DEPENDENCIES" ${ARGN})
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS ${target} EXPORT ${target}Targets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  set(config_dir ${CMAKE_INSTALL_LIBDIR}/cmake/${target})
  install(EXPORT ${target}Targets NAMESPACE ${target}:: DESTINATION ${config_dir})
  set(content "include(CMakeFindDependencyMacro)\n")
  foreach(dep IN LISTS ARG_DEPENDENCIES)
    string(APPEND content "find_dependency(${dep})\n")
  endforeach()
  string(APPEND content "include(\"\${CMAKE_CURRENT_LIST_DIR}/${target}Targets.cmake\")\n${ARG_EXTRA_CONFIG}\n")
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/${target}Config.cmake "${content}")
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/${target}ConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/${target}Config.cmake ${CMAKE_CURRENT_BINARY_DIR}/${target}ConfigVersion.cmake
    DESTINATION ${config_dir})
endfunction()

# cavla_add_tests(<target> LINK <libraries>... SOURCES <files>... [LABELS <label>...])
# A package's GoogleTest executable: cavla_target_defaults(), gtest_main, CAVLA_CONFIG_DIR and
# CAVLA_TEST_DATA_DIR pointing into the workspace, and one CTest test per TEST().
function(cavla_add_tests target)
  cmake_parse_arguments(ARG "" "" "LINK;SOURCES;LABELS" ${ARGN})
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_executable(${target} ${ARG_SOURCES})
  cavla_target_defaults(${target})
  target_link_libraries(${target} PRIVATE ${ARG_LINK} GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    CAVLA_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../configs"
    CAVLA_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../test_data")
  if(ARG_LABELS)
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "${ARG_LABELS}")
  else()
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

# cavla_add_examples(<package> <example>...)
# The numbered examples of a package (option CAVLA_BUILD_EXAMPLES, on by default):
# examples/<example>.cpp -> <package>_<example>, linked to <package>, with CAVLA_CONFIG_DIR and
# CAVLA_TEST_DATA_DIR pointing into the workspace.
function(cavla_add_examples package)
  option(CAVLA_BUILD_EXAMPLES "Build the numbered examples" ON)
  if(NOT CAVLA_BUILD_EXAMPLES)
    return()
  endif()
  foreach(example ${ARGN})
    add_executable(${package}_${example} examples/${example}.cpp)
    cavla_target_defaults(${package}_${example})
    target_link_libraries(${package}_${example} PRIVATE ${package})
    target_compile_definitions(${package}_${example} PRIVATE
      CAVLA_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../configs"
      CAVLA_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../test_data")
  endforeach()
endfunction()

# cavla_add_library(<target> <sources>...)
# A package's shared library: the <target>::<target> alias, cavla_target_defaults(), and
# include/ as its public header directory.
function(cavla_add_library target)
  include(GNUInstallDirs)
  add_library(${target} SHARED ${ARGN})
  add_library(${target}::${target} ALIAS ${target})
  cavla_target_defaults(${target})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endfunction()
