# compareMeshes: the renderer (core) and the CGAL distances (isospline_mesh) together, so neither
# the core nor the mesh library depends on the other's stage.
file(GLOB ISOSPLINE_COMPARE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(isospline_compare STATIC ${ISOSPLINE_COMPARE_SOURCES})
target_link_libraries(isospline_compare PUBLIC isospline_core isospline_mesh PRIVATE isospline_warnings)
