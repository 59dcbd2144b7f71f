# cstr-hmi (docs/hmi.md): its HTTP decisions as unit tests, its API and its page against real
# services on a private domain.
add_executable(cstr_hmi_tests test_hmi_api.cpp)
target_link_libraries(cstr_hmi_tests PRIVATE cstr_hmi_core cstr_historian_store GTest::gtest_main cstr_warnings)
gtest_discover_tests(cstr_hmi_tests PROPERTIES LABELS unit)

# The API with real processes on a private domain: 401/403/422 and bad input (api_test.py).
add_test(NAME hmi.api COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/api_test.py ${CMAKE_BINARY_DIR}/bin)
# The review view: a live run recorded by cstr-historian, read back through --historian-db.
add_test(NAME hmi.history COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/history_test.py ${CMAKE_BINARY_DIR}/bin)
# The page in Debian's chromium (puppeteer-core from tests/hmi/package-lock.json); the screenshot
# of docs/hmi.md (docs/figures/hmi.png) is a copy of test-out/hmi/hmi.png from this run. Skipped (77) without chromium or puppeteer-core.
add_test(NAME hmi.browser COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.py ${CMAKE_BINARY_DIR}/bin
                                  ${CMAKE_BINARY_DIR}/test-out/hmi/hmi.png)
# HTTPS with the deployment CA's server certificate (make_certs.sh), the slowloris and stream caps,
# the failed-login throttle (tls_test.py).
add_test(NAME hmi.tls COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tls_test.py ${CMAKE_BINARY_DIR}/bin)
# Under DDS Security: a swap through the API, recorded as alice via cstr-hmi, authenticated.
add_test(NAME hmi.secure_identity COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/secure_identity_test.py
                                          ${CMAKE_BINARY_DIR}/bin)
# docs/operations.md, "Securing a plant network", every command of it in order.
add_test(NAME ops.secure_walkthrough COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/secure_walkthrough.py
                                             ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(hmi.api hmi.history hmi.browser hmi.tls hmi.secure_identity ops.secure_walkthrough PROPERTIES
                     LABELS "hmi;integration" ${CSTR_LOOP_TEST} TIMEOUT 300 SKIP_RETURN_CODE 77)
