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

# Pinocchio's prefix (the pin wheel's cmeel.prefix) and Eigen's headers (cmeel-eigen's), as the build
# environment's Python finds them; plain variables, not CMake's cache, so that a rebuild in a new build
# environment (pip's isolated one is a new temporary folder every time) never reuses a path that is gone.
execute_process(
  COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/src/cpp/find_deps.py"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE found_deps RESULT_VARIABLE found)
if(NOT found EQUAL 0)
  message(FATAL_ERROR "ftsmc: could not locate Pinocchio and Eigen: ${found_deps}")
endif()
list(GET found_deps 0 CMEEL_PREFIX)
list(GET found_deps 1 EIGEN_DIR)
list(LENGTH found_deps n_deps)
set(MUJOCO_INCLUDE "")
if(n_deps GREATER 2)
  list(GET found_deps 2 MUJOCO_INCLUDE)
endif()
foreach(need "${CMEEL_PREFIX}/include/pinocchio/multibody.hpp" "${EIGEN_DIR}/Eigen/Core"
        "${CMEEL_PREFIX}/lib/libpinocchio_default.so" "${CMEEL_PREFIX}/lib/libboost_serialization.so")
  if(NOT EXISTS "${need}")
    message(FATAL_ERROR "ftsmc: ${need} not found (the pin and cmeel-eigen wheels are build requirements)")
  endif()
endforeach()
# numpy's headers (its C API makes the arrays a Python law is called with)
execute_process(COMMAND "${Python_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE NUMPY_INCLUDE RESULT_VARIABLE numpy_found)
if(NOT numpy_found EQUAL 0)
  message(FATAL_ERROR "ftsmc: numpy's headers not found (numpy is a build requirement)")
endif()
set(PINOCCHIO_LIB "${CMEEL_PREFIX}/lib/libpinocchio_default.so")
set(BOOST_SER_LIB "${CMEEL_PREFIX}/lib/libboost_serialization.so")
message(STATUS "ftsmc: Pinocchio from ${CMEEL_PREFIX}")

option(FTSMC_NOSTRIP "keep the symbols of ftsmc._loop (for profiling)" OFF)
if(FTSMC_NOSTRIP)
  nanobind_add_module(_loop NB_STATIC NOMINSIZE NOSTRIP src/cpp/loop.cpp)
else()
  nanobind_add_module(_loop NB_STATIC NOMINSIZE src/cpp/loop.cpp)
endif()
target_include_directories(_loop SYSTEM PRIVATE "${CMEEL_PREFIX}/include" "${EIGEN_DIR}" "${NUMPY_INCLUDE}")
target_compile_definitions(_loop PRIVATE PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION BOOST_MPL_LIMIT_LIST_SIZE=30
  BOOST_MPL_LIMIT_VECTOR_SIZE=30 BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12)
# strict IEEE arithmetic, as the numba kernels (fastmath=False): the loop's results match the Python loop's to the bit
target_compile_options(_loop PRIVATE -ffp-contract=off -fno-fast-math)
target_link_libraries(_loop PRIVATE "${PINOCCHIO_LIB}" "${BOOST_SER_LIB}")
# MuJoCo's headers (the mujoco-core wheel, a build requirement): its types for the MuJoCo plant; the library
# is not linked: ftsmc.plants.mujoco hands the loop the addresses of mj_step and mjcb_control in the mujoco
# package's own libmujoco at run time
if(MUJOCO_INCLUDE)
  target_include_directories(_loop SYSTEM PRIVATE "${MUJOCO_INCLUDE}")
  target_compile_definitions(_loop PRIVATE FTSMC_MUJOCO)
  message(STATUS "ftsmc: MuJoCo's headers from ${MUJOCO_INCLUDE}")
else()
  message(STATUS "ftsmc: no MuJoCo headers (mujoco-core): the loop is built without the MuJoCo plant")
endif()
# An exported law's runtime (src/cpp/export/runtime.cpp, the C ABI of src/cpp/export/ftsmc_law.h): a static,
# position-independent library installed beside the package, which `ftsmc export` links with a law's kernel
# object and its generated configuration into one shared library (a link, no compile of Pinocchio's headers)
add_library(ftsmc_law_runtime STATIC src/cpp/export/runtime.cpp)
set_target_properties(ftsmc_law_runtime PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(ftsmc_law_runtime SYSTEM PRIVATE "${CMEEL_PREFIX}/include" "${EIGEN_DIR}")
target_compile_definitions(ftsmc_law_runtime PRIVATE PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
  BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30 BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
  BOOST_FUSION_INVOKE_MAX_ARITY=12)
target_compile_options(ftsmc_law_runtime PRIVATE -ffp-contract=off -fno-fast-math)
install(TARGETS ftsmc_law_runtime ARCHIVE DESTINATION ftsmc/export)
# the C side of an export (the header, the configuration's header, the C example, its CMake file, the CMake package
# template), which `ftsmc export` copies into an export folder or compiles against: installed beside the runtime
install(FILES src/cpp/export/ftsmc_law.h src/cpp/export/law_config.h src/cpp/export/example.c
  src/cpp/export/example_CMakeLists.txt src/cpp/export/ftsmc_lawConfig.cmake.in DESTINATION ftsmc/export/c)
# libpinocchio_default is found where the pin wheel puts it, beside the installed ftsmc
set_target_properties(_loop PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib" BUILD_WITH_INSTALL_RPATH ON)
install(TARGETS _loop LIBRARY DESTINATION ftsmc)
# the bundled two-link arm, beside the package in a wheel (an editable install reads robots/ in the tree)
install(DIRECTORY robots/ DESTINATION ftsmc/_robots)
