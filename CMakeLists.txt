# ftsmc's compiled closed loop, ftsmc._loop (built by scikit-build-core when ftsmc is installed).
# Pinocchio's headers and libpinocchio_default come from the `pin` wheel (its cmeel.prefix), Eigen's
# headers from `cmeel-eigen`; both are build requirements in pyproject.toml.
cmake_minimum_required(VERSION 3.18)
project(ftsmc_loop LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# the cmeel prefix holding Pinocchio (found without importing it)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import importlib.util, pathlib; print(pathlib.Path(importlib.util.find_spec('pinocchio').origin).parents[4])"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE CMEEL_PREFIX RESULT_VARIABLE found)
if(NOT found EQUAL 0 OR NOT EXISTS "${CMEEL_PREFIX}/include/pinocchio")
  message(FATAL_ERROR "ftsmc: Pinocchio's headers not found (the pin wheel's cmeel.prefix); got '${CMEEL_PREFIX}'")
endif()
find_path(EIGEN_DIR Eigen/Core PATHS "${CMEEL_PREFIX}/include/eigen3" NO_DEFAULT_PATH)
if(NOT EIGEN_DIR)
  message(FATAL_ERROR "ftsmc: Eigen's headers not found under ${CMEEL_PREFIX}/include/eigen3 (the cmeel-eigen package)")
endif()
find_library(PINOCCHIO_LIB pinocchio_default PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
find_library(BOOST_SER_LIB boost_serialization PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH REQUIRED)
message(STATUS "ftsmc: Pinocchio from ${CMEEL_PREFIX}")

option(FTSMC_NOSTRIP "keep the symbols of ftsmc._loop (for profiling)" OFF)
if(FTSMC_NOSTRIP)
  nanobind_add_module(_loop NB_STATIC NOMINSIZE NOSTRIP src/cpp/loop.cpp)
else()
  nanobind_add_module(_loop NB_STATIC NOMINSIZE src/cpp/loop.cpp)
endif()
target_include_directories(_loop SYSTEM PRIVATE "${CMEEL_PREFIX}/include" "${EIGEN_DIR}")
target_compile_definitions(_loop PRIVATE PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION BOOST_MPL_LIMIT_LIST_SIZE=30
  BOOST_MPL_LIMIT_VECTOR_SIZE=30 BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12)
# strict IEEE arithmetic, as the numba kernels (fastmath=False): the loop's results match the Python loop's to the bit
target_compile_options(_loop PRIVATE -ffp-contract=off -fno-fast-math)
target_link_libraries(_loop PRIVATE "${PINOCCHIO_LIB}" "${BOOST_SER_LIB}")
# libpinocchio_default is found where the pin wheel puts it, beside the installed ftsmc
set_target_properties(_loop PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib" BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _loop LIBRARY DESTINATION ftsmc)
# the bundled two-link arm, beside the package in a wheel (an editable install reads robots/ in the tree)
install(DIRECTORY robots/ DESTINATION ftsmc/_robots)
