find_package(CGAL REQUIRED)
file(GLOB ISOSPLINE_MESH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(isospline_mesh STATIC ${ISOSPLINE_MESH_SOURCES})
# CGAL stays PRIVATE: its -frounding-math must not leak into the core or the renderer.
target_link_libraries(isospline_mesh PUBLIC isospline_core PRIVATE isospline_warnings CGAL::CGAL)
