/* Key files and random seeds (see tsc_keyfile.h). */
#define _DEFAULT_SOURCE /* getrandom */
#include "tsc_keyfile.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/random.h>

#define KEYFILE_MAX 4096u

int tsc_keyfile_load(const char *path, uint8_t node, tsc_sec_keys_t *keys, char *err, size_t err_len)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        snprintf(err, err_len, "%s: cannot open the key file: %s", path, strerror(errno));
        return TSC_KEYFILE_EIO;
    }
    char text[KEYFILE_MAX];
    size_t len = fread(text, 1, sizeof text, f);
    int read_failed = ferror(f);
    fclose(f);
    if (read_failed) {
        snprintf(err, err_len, "%s: cannot read the key file", path);
        return TSC_KEYFILE_EIO;
    }
    uint8_t fleet[TSC_SEC_KEY_LEN];
    size_t bad = 0;
    if (tsc_sec_parse_key(text, len, fleet, &bad) != TSC_SEC_OK) {
        size_t line = 1, col = 1;
        for (size_t i = 0; i < bad && i < len; i++) {
            line += text[i] == '\n';
            col = text[i] == '\n' ? 1 : col + 1;
        }
        snprintf(err, err_len, "%s:%zu:%zu: not a fleet key: expected 64 hex digits on one line%s", path, line, col,
                 bad >= len ? " (the file ends early)" : "");
        return TSC_KEYFILE_EKEY;
    }
    tsc_sec_keys_t k;
    int rc = tsc_sec_derive(fleet, node, &k);
    memset(fleet, 0, sizeof fleet);
    if (rc != TSC_SEC_OK) {
        snprintf(err, err_len, "%s: cannot derive the keys of node %u: %s", path, node, tsc_sec_strerror(rc));
        return TSC_KEYFILE_EKEY;
    }
    *keys = k;
    return TSC_KEYFILE_OK;
}

int tsc_keyfile_random(uint8_t *buf, size_t n, char *err, size_t err_len)
{
    size_t got = 0;
    while (got < n) {
        ssize_t k = getrandom(buf + got, n - got, 0);
        if (k < 0 && errno == EINTR) {
            continue;
        }
        if (k <= 0) {
            snprintf(err, err_len, "no random source (getrandom): %s", strerror(errno));
            return TSC_KEYFILE_EIO;
        }
        got += (size_t)k;
    }
    return TSC_KEYFILE_OK;
}
