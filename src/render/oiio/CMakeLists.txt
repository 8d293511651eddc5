# The image module (include/isospline/render/image_module.h): OpenImageIO in a shared object of
# its own, loaded on first use, so that programs which write PNG (the common case) never load
# OpenImageIO's ~260 libraries. Beside build/isospline, where the library looks for it first.
add_library(isospline_image_oiio MODULE oiio_image_writer.cpp)
target_include_directories(isospline_image_oiio PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(isospline_image_oiio PRIVATE isospline_warnings PkgConfig::OIIO)
set_target_properties(isospline_image_oiio PROPERTIES PREFIX "" OUTPUT_NAME isospline_image_oiio
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR} CXX_VISIBILITY_PRESET hidden)
