cmake_minimum_required(VERSION 3.20)
# C is needed by ITK's configuration (docs/conventions.md, "Library facts").
project(isospline VERSION 0.1.0 DESCRIPTION "Exact B-spline isosurface ray tracer" LANGUAGES C CXX)

option(ISOSPLINE_WERROR "Treat warnings as errors" OFF)
option(ISOSPLINE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ISOSPLINE_FUZZ "Build only the libFuzzer targets (needs clang)" OFF)
option(ISOSPLINE_BENCHMARKS "Build the Google Benchmark executable" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Link-time optimisation in Release builds with GCC (not for the sanitizer or fuzz builds): the
# hot paths cross files (the cells' callbacks, the root finder, the float pass and the patch; the
# camera, shading and compositing of both geometries), and inlining across them took about 5% off the
# implicit render and 8-10% off the triangles' (docs/renderer.md, "Throughput work of 2026-12-25,
# third session"). The per-file -ffp-contract=off below survives it (GCC keeps optimisation
# options per function through LTO), and the bit-for-bit tests of the vector paths pass under it.
option(ISOSPLINE_LTO "Link-time optimisation in Release builds (GCC)" ON)
if(ISOSPLINE_LTO AND CMAKE_BUILD_TYPE STREQUAL "Release" AND NOT ISOSPLINE_SANITIZE AND NOT ISOSPLINE_FUZZ
   AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  include(CheckIPOSupported)
  check_ipo_supported(RESULT ISOSPLINE_LTO_SUPPORTED LANGUAGES C CXX)
  if(ISOSPLINE_LTO_SUPPORTED)
    set(CMAKE_INTERPROCEDURAL_OPTIMIZATION ON)
    # GCC 12 warns at the LTO link about std::string concatenations inlined across files
    # (-Wstringop-overflow on char_traits' memcpy with an impossible size: a known false positive
    # of its range analysis, not reported without LTO).
    add_link_options(-Wno-stringop-overflow)
  endif()
endif()

# Small structs cleared by vector stores: GCC's generic x86-64 tuning clears any of 33 bytes or
# more with `rep stos`, a microcoded start of tens of cycles, and the cells' intersect callback
# zeroes its 88-byte RootStats per call (implicit renders -1.2%; the triangles' 0.985 / 0.990,
# within the noise of 5 alternations; docs/renderer.md, "fourth session"). For every file: under LTO the link's code generation takes
# the strategy for the whole program anyway (a per-file option reached the renderer's functions
# too), so a per-file option would only make the LTO and non-LTO builds differ.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_options(-mmemset-strategy=vector_loop:256:noalign,libcall:-1:noalign)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# Warnings and sanitizers as an INTERFACE target every project target links.
add_library(isospline_warnings INTERFACE)
target_compile_options(isospline_warnings INTERFACE -Wall -Wextra $<$<BOOL:${ISOSPLINE_WERROR}>:-Werror>)
if(ISOSPLINE_SANITIZE)
  target_compile_options(isospline_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(isospline_warnings INTERFACE -fsanitize=address,undefined)
endif()
# DCHECKs (core/check.h) run in debug and sanitizer builds, not in release.
if(ISOSPLINE_SANITIZE)
  target_compile_definitions(isospline_warnings INTERFACE ISOSPLINE_DCHECKS)
endif()

# include(CTest) must precede find_package(CGAL): CGAL switches BUILD_TESTING off.
include(CTest)

find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
find_package(TBB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)

if(ISOSPLINE_FUZZ)
  # Fuzz targets need only the header parsers of the core; no Embree, OIIO, CGAL or ITK.
  add_subdirectory(tests/fuzz)
  return()
endif()

find_package(embree 3.13 REQUIRED)
# OpenImageIO's CMake config in bookworm lists /usr/include/opencv4 and needs openimageio-tools;
# pkg-config gives a clean imported target instead (docs/conventions.md, "Library facts").
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
# PNG, the common output, is encoded with libpng; OpenImageIO writes the other formats from a
# module loaded on first use (include/isospline/render/image_module.h).
find_package(PNG REQUIRED)

# The core: everything but CGAL and ITK, so its compile flags stay plain (CGAL adds
# -frounding-math to whatever links it; ITK adds global include directories).
# One folder per stage of the data flow (docs/architecture.md); the ITK and CGAL subfolders are
# libraries of their own.
set(ISOSPLINE_STAGES core volume field mesh trace scene render)
set(ISOSPLINE_CORE_SOURCES)
foreach(stage ${ISOSPLINE_STAGES})
  file(GLOB stage_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${stage}/*.cpp)
  list(APPEND ISOSPLINE_CORE_SOURCES ${stage_sources})
endforeach()
add_library(isospline_core STATIC ${ISOSPLINE_CORE_SOURCES})
# The root finder's float pass bounds the roundings of both passes operation by operation
# (docs/root_finding.md, "Float first pass"), and its AVX2 and baseline code must round alike:
# no fused multiply-add contraction (GCC contracts by default in C++ where FMA is enabled, as
# under -march=native). The same holds for the prefilter's float recursions, the per-cell float
# bounds (whose slack counts the additions) and the cell Bezier conversion and patch gradient,
# whose AVX2 and baseline paths are tested to give the same bits. The cells' callbacks compile the
# root finder's code too (root_find_kernels.h), for the baseline, AVX2 and AVX-512, which has FMA;
# the shell tests (iso_cell_shell_kernels.h) are compiled alike in every file that has them.
set_source_files_properties(src/trace/root_find.cpp src/trace/float_reject.cpp src/field/prefilter.cpp
  src/trace/iso_geometry.cpp src/trace/iso_geometry_avx2.cpp src/trace/iso_geometry_avx512.cpp src/trace/iso_cell_shell.cpp
  src/field/cell_bounds.cpp src/field/spline_field.cpp src/field/bezier_patch.cpp
  PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_include_directories(isospline_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(isospline_core
  PUBLIC TBB::tbb nlohmann_json::nlohmann_json fmt::fmt
  PRIVATE isospline_warnings embree PNG::PNG ZLIB::ZLIB Threads::Threads ${CMAKE_DL_LIBS})
# The image module, built with the core and found by its build-tree path when the program is
# not beside it (tests, the Python module).
add_subdirectory(src/render/oiio)
add_dependencies(isospline_core isospline_image_oiio)
set_property(SOURCE src/render/image_module.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  ISOSPLINE_IMAGE_MODULE_BUILD_PATH="$<TARGET_FILE:isospline_image_oiio>")

# Volume readers that go through ITK/GDCM (NIfTI, MetaImage, DICOM): one directory scope so
# ITK's use-file touches nothing else.
add_subdirectory(src/volume/itk)
# Marching cubes into CGAL, distances: the only targets that compile against CGAL.
add_subdirectory(src/mesh/cgal)
# The mesh-versus-implicit comparison: the renderer and the CGAL distances together.
add_subdirectory(src/render/compare)

# The browser viewer (`isospline view`), a front end of its own that the executable links.
add_subdirectory(src/view)

file(GLOB ISOSPLINE_CMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cmd/*.cpp)
add_executable(isospline ${ISOSPLINE_CMD_SOURCES})
target_compile_definitions(isospline PRIVATE ISOSPLINE_VERSION="${PROJECT_VERSION}")
target_link_libraries(isospline PRIVATE isospline_core isospline_mesh isospline_compare isospline_itk isospline_view
  isospline_warnings CLI11::CLI11 embree)

# The MPI front end (isospline-mpi, docs/mpi.md): built when an MPI C library is found (CI
# installs Open MPI, so its tests run there).
find_package(MPI COMPONENTS C)
if(MPI_C_FOUND)
  add_subdirectory(src/mpi)
else()
  message(STATUS "MPI not found: isospline-mpi and its tests are not built")
endif()

# The Python module (ISOSPLINE_PYTHON, on when python3-dev and pybind11 are found).
add_subdirectory(python)

if(BUILD_TESTING)
  add_subdirectory(tests)
  # The viewer's tests run the real `isospline view` (and a headless browser when installed).
  add_subdirectory(tests/view)
endif()
