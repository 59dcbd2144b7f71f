# cmake -DSRC=services/hmi/web -DDST=build/share/cstr/web -P CopyWebRoot.cmake
# The HMI's page and the one npm package it serves (uPlot, installed by scripts/setup.sh's npm ci);
# file(COPY) copies only what changed.
file(COPY ${SRC}/app.js ${SRC}/favicon.svg ${SRC}/index.html ${SRC}/style.css DESTINATION ${DST})
if(EXISTS ${SRC}/node_modules/uplot/dist)
  file(COPY ${SRC}/node_modules/uplot/dist DESTINATION ${DST}/node_modules/uplot)
endif()
