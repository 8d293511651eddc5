# The viewer's tests run the real `isospline view --port 0` on loopback addresses only.
# view_server: every endpoint, errors, security, concurrency, cancellation, clean shutdown.
# view_browser: headless Chromium through Selenium; skipped (exit 77) when it is not installed.
set(VIEW_TEST_ENV "ISOSPLINE_EXE=$<TARGET_FILE:isospline>" "ISOSPLINE_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
add_test(NAME view_server
         COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/view_server_test.py
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(view_server PROPERTIES ENVIRONMENT "${VIEW_TEST_ENV}" TIMEOUT 120)
add_test(NAME view_browser
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/view_browser_test.py
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(view_browser PROPERTIES ENVIRONMENT "${VIEW_TEST_ENV}" TIMEOUT 120 SKIP_RETURN_CODE 77)
