# isospline-mpi: the render command over MPI ranks (docs/mpi.md). The MPI code is transport only;
# bricks, region reads, brick frames and compositing are the library's. The render command's
# options come from src/cmd (render_options.h, the one entry point tests/layout_test.py allows).
set(ISOSPLINE_RENDER_OPTION_SOURCES
  ${PROJECT_SOURCE_DIR}/src/cmd/render_options.cpp
  ${PROJECT_SOURCE_DIR}/src/cmd/render_overrides.cpp
  ${PROJECT_SOURCE_DIR}/src/cmd/volume_options.cpp)
file(GLOB MPI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(isospline-mpi ${MPI_SOURCES} ${ISOSPLINE_RENDER_OPTION_SOURCES})
target_link_libraries(isospline-mpi PRIVATE isospline_core isospline_itk isospline_warnings MPI::MPI_C
  CLI11::CLI11 embree)
# The C API from C++: without these, mpi.h pulls in the deprecated C++ bindings, which need a
# library the C component does not link.
target_compile_definitions(isospline-mpi PRIVATE OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
# Beside build/isospline, where scripts and tests look for it.
set_target_properties(isospline-mpi PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
