# The browser viewer (`isospline view`): a front end over the library's Renderer, linked into the
# `isospline` executable, which registers it through view_command.h.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# The page (plain HTML/JS/CSS in page/) becomes string constants of a generated header: the binary
# serves it with no files beside it and no build step of its own.
set(VIEW_PAGE_FILES index.html viewer.js viewer.css)
set(VIEW_PAGE_SOURCES)
foreach(name ${VIEW_PAGE_FILES})
  list(APPEND VIEW_PAGE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/page/${name})
endforeach()
string(REPLACE ";" "," VIEW_PAGE_LIST "${VIEW_PAGE_FILES}")
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/view_page.h
  COMMAND ${CMAKE_COMMAND} -DPAGE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/page -DPAGE_FILES=${VIEW_PAGE_LIST}
          -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/view_page.h -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_page.cmake
  DEPENDS ${VIEW_PAGE_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_page.cmake
  COMMENT "Embedding the viewer page"
  VERBATIM)

file(GLOB VIEW_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(isospline_view STATIC ${VIEW_SOURCES} ${CMAKE_CURRENT_BINARY_DIR}/view_page.h)
target_include_directories(isospline_view PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(isospline_view
  PUBLIC CLI11::CLI11
  PRIVATE isospline_core isospline_warnings PkgConfig::HTTPLIB Threads::Threads)
