# ITK's use-file registers the IO factories; keep it scoped to this directory.
find_package(ITK 5.2 REQUIRED COMPONENTS ITKCommon ITKIOImageBase ITKIONRRD ITKIONIFTI ITKIOMeta
             ITKIOGDCM ITKIORAW ITKIOJPEG)
include(${ITK_USE_FILE})
file(GLOB ISOSPLINE_ITK_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(isospline_itk STATIC ${ISOSPLINE_ITK_SOURCES})
target_link_libraries(isospline_itk PUBLIC isospline_core PRIVATE isospline_warnings ${ITK_LIBRARIES})
# GDCM itself (ITK links it already) for the test-support DICOM writer's implicit-VR rewrite.
find_package(GDCM REQUIRED)
target_include_directories(isospline_itk SYSTEM PRIVATE ${GDCM_INCLUDE_DIRS})
target_link_libraries(isospline_itk PRIVATE gdcmMSFF)
