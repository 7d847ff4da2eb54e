#!/usr/bin/env bash
# Writes the HTTP fuzzer's seeds into folder $1: a GET, a keep-alive pair, a chunked POST with
# a trailer, and issue 35's attack (a trailer field of 65,600 bytes). Byte 0: the read size - 1.
set -euo pipefail
d="$1"
mkdir -p "$d"
printf '\x07GET /api/v1/health HTTP/1.1\r\nHost: x\r\n\r\n' >"$d/get"
printf '\xffGET /a HTTP/1.1\r\nHost: x\r\n\r\nGET /b HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n' \
  >"$d/pipelined"
printf '\x03POST /api/v1/points HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\nContent-Type: application/json\r\n\r\n4;ext=1\r\n{"a"\r\n3\r\n:1}\r\n0\r\nX-Trailer: yes\r\nX-Other: 2\r\n\r\n' \
  >"$d/chunked-trailer"
printf '\x20PUT /api/v1/worker/runs/k/h5 HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\n\r\nhello' >"$d/put"
{
  printf '\xffGET /api/v1/health HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n0\r\nX-T: '
  head -c 65600 /dev/zero | tr '\0' t
  printf '\r\n\r\n'
} >"$d/trailer-65600"
