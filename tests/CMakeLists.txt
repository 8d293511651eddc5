find_package(Catch2 2 REQUIRED)
include(Catch)

file(GLOB_RECURSE ISOSPLINE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
# The render command's overrides (tests/cmd) are compiled in from src/cmd, which the tests include
# as "cmd/render_overrides.h".
add_executable(isospline_tests ${ISOSPLINE_TEST_SOURCES} ${PROJECT_SOURCE_DIR}/src/cmd/render_overrides.cpp)
target_include_directories(isospline_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(isospline_tests PRIVATE
  ISOSPLINE_NO_SHORT_CHECKS
  ISOSPLINE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ISOSPLINE_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  ISOSPLINE_EXE="$<TARGET_FILE:isospline>")
target_link_libraries(isospline_tests PRIVATE isospline_core isospline_mesh isospline_compare isospline_itk isospline_warnings
  Catch2::Catch2WithMain embree PkgConfig::OIIO ZLIB::ZLIB)
add_dependencies(isospline_tests isospline)
catch_discover_tests(isospline_tests)
# The field's tests again with the AVX2 paths that cpuHasAvx2 chooses turned off, so that on an
# AVX2 machine the baseline code of the prefilter's x pass, the macrocell windows and the per-cell
# bounds runs on whole groups too (the cli test compares the two paths' images bit for bit); and
# the packet tests, in the cells' baseline callbacks with the root finder's SSE2 kernels.
add_test(NAME baseline_isa COMMAND isospline_tests "[prefilter],[cell-bounds],[spline],[packet]")
set_tests_properties(baseline_isa PROPERTIES ENVIRONMENT "ISOSPLINE_NO_AVX2=1")
# The packet tests again with the root finder's AVX2 paths forced: on an AVX-512 machine the
# default run takes the 16-lane callback path (clipToCellLanes16) in the AVX-512 callbacks, this
# one the four-lane path in the AVX2 callbacks (IsoGeometry::callbackTarget).
add_test(NAME packets_avx2_isa COMMAND isospline_tests "[packet]")
set_tests_properties(packets_avx2_isa PROPERTIES ENVIRONMENT "ISOSPLINE_ROOT_ISA=avx2")

# The program on emulated CPUs without AVX-512 (Haswell: the AVX2 callbacks) and without AVX
# (Nehalem: the baseline ones): no SIGILL, the kernels those CPUs allow, and the host's image bit
# for bit (skipped without qemu-x86_64). Not in
# the sanitizer build: ASan's shadow memory does not map under QEMU's user mode.
if(NOT ISOSPLINE_SANITIZE)
  add_test(NAME cpu_targets COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/trace/cpu_targets_test.py
           $<TARGET_FILE:isospline>)
  set_tests_properties(cpu_targets PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()

# Command-line behaviour (exit codes, messages) is checked against the real executable.
add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cmd/cli_test.sh $<TARGET_FILE:isospline>
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# Hostile inputs (issue 17): broken files of every format, made by the script in a temp folder;
# each must exit 1 naming the file, without a signal, a hang or 100 MB of memory.
add_test(NAME hostile_inputs COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/volume/hostile_corpus.py
         $<TARGET_FILE:isospline>)
# Atomic outputs: a nearly full tmpfs for every output kind (root only; skipped without), and
# SIGINT/SIGTERM during the write of a large EXR.
add_test(NAME output_safety COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cmd/output_safety_test.py
         $<TARGET_FILE:isospline>)
# Out of memory under `prlimit --as`: every failure names what it was allocating. Not in the
# sanitizer build, whose shadow memory reserves terabytes of address space.
if(NOT ISOSPLINE_SANITIZE)
  add_test(NAME memory_limit COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cmd/memory_limit_test.py
           $<TARGET_FILE:isospline>)
endif()

# isospline-mpi against isospline (docs/mpi.md): np 1, 2, 3, 4 on this machine (oversubscribed,
# as root in CI), images and --stats compared, and the failure cases; bounded by a timeout.
if(TARGET isospline-mpi AND MPIEXEC_EXECUTABLE)
  add_test(NAME mpi_render COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_render_test.py
           $<TARGET_FILE:isospline> $<TARGET_FILE:isospline-mpi> ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/../shared/data
           ${MPIEXEC_EXECUTABLE})
  set_tests_properties(mpi_render PROPERTIES TIMEOUT 300)
elseif(TARGET isospline-mpi)
  message(WARNING "isospline-mpi is built but no mpiexec was found: the mpi_render test is not registered")
endif()

# The stage layout (docs/architecture.md): no include from a lower stage to a higher one, no cycle
# between stage folders. layout_selftest proves the check fails on trees with forbidden edges.
add_test(NAME layout COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/layout_test.py ${PROJECT_SOURCE_DIR})
add_test(NAME layout_selftest COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/layout_test.py --self-test)

# libFuzzer targets replay their seed corpus in the GCC build (no fuzzing engine needed).
add_subdirectory(fuzz)

if(ISOSPLINE_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB ISOSPLINE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  if(ISOSPLINE_BENCH_SOURCES)
    add_executable(isospline_bench ${ISOSPLINE_BENCH_SOURCES})
    target_include_directories(isospline_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(isospline_bench PRIVATE
      ISOSPLINE_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")
    target_link_libraries(isospline_bench PRIVATE isospline_core isospline_mesh isospline_itk
      isospline_warnings benchmark::benchmark embree)
  endif()
endif()
