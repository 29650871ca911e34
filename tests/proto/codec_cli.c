/* Line-oriented front end to the C codec, for the cantools agreement test
 * (tests/python/test_codec_agreement.py). One request per stdin line:
 *   encode MESSAGE NODE V1 V2 ... Vn     (values in DBC signal order; physical units)
 *   decode ID_HEX PAYLOAD_HEX|-
 * One answer per line:
 *   ok ID_HEX PAYLOAD_HEX                 (encode)
 *   ok MESSAGE NODE V1 ... Vn             (decode, %.9g)
 *   refused REASON SIGNAL                 (REASON as in the vectors file, SIGNAL or -)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsc_proto.h"

static const char *reason_name(int rc)
{
    switch (rc) {
    case TSC_CODEC_EID: return "ID";
    case TSC_CODEC_EFORMAT: return "FORMAT";
    case TSC_CODEC_EDLC: return "DLC";
    case TSC_CODEC_ENAN: return "NAN";
    case TSC_CODEC_ERANGE: return "RANGE";
    case TSC_CODEC_EMUX: return "MUX";
    default: return "ARG";
    }
}

static void refused(int rc, const tsc_codec_fault_t *fault)
{
    const char *sig = "-";
    if (fault->msg != NULL && fault->signal > 0u) {
        sig = fault->msg->signals[fault->signal - 1u].name;
    }
    printf("refused %s %s\n", reason_name(rc), sig);
}

static void do_encode(char *save)
{
    const char *name = strtok_r(NULL, " \n", &save);
    const char *node = strtok_r(NULL, " \n", &save);
    const tsc_codec_msg_t *m = NULL;
    for (unsigned i = 0; name != NULL && i < TSC_PROTO_MESSAGE_COUNT; i++) {
        if (strcmp(tsc_proto_messages[i]->name, name) == 0) {
            m = tsc_proto_messages[i];
        }
    }
    if (m == NULL || node == NULL) {
        printf("error bad request\n");
        return;
    }
    float v[TSC_PROTO_SIGNALS_MAX] = {0};
    for (unsigned i = 0; i < m->n_signals; i++) {
        const char *t = strtok_r(NULL, " \n", &save);
        v[i] = t != NULL ? strtof(t, NULL) : 0.0f;
    }
    tsc_can_frame_t f;
    tsc_codec_fault_t fault = {NULL, 0u};
    int rc = tsc_codec_encode(m, (uint8_t)strtoul(node, NULL, 10), v, &f, &fault);
    if (rc != TSC_CODEC_OK) {
        refused(rc, &fault);
        return;
    }
    printf("ok %03X ", (unsigned)f.id);
    for (unsigned i = 0; i < f.dlc; i++) {
        printf("%02X", f.data[i]);
    }
    printf("\n");
}

static void do_decode(char *save)
{
    const char *id = strtok_r(NULL, " \n", &save);
    const char *hex = strtok_r(NULL, " \n", &save);
    if (id == NULL || hex == NULL) {
        printf("error bad request\n");
        return;
    }
    tsc_can_frame_t f = {(uint32_t)strtoul(id, NULL, 16), 0u, 0u, {0}};
    size_t n = strcmp(hex, "-") == 0 ? 0u : strlen(hex) / 2u;
    for (size_t i = 0; i < n && i < TSC_CAN_MAX_DLC; i++) {
        unsigned b = 0;
        sscanf(hex + 2u * i, "%2x", &b);
        f.data[i] = (uint8_t)b;
    }
    f.dlc = (uint8_t)(n > TSC_CAN_MAX_DLC ? TSC_CAN_MAX_DLC : n);
    const tsc_codec_msg_t *m = tsc_proto_find(f.id, f.flags);
    if (m == NULL) {
        printf("refused ID -\n");
        return;
    }
    float v[TSC_PROTO_SIGNALS_MAX];
    uint8_t node = 0u;
    tsc_codec_fault_t fault = {NULL, 0u};
    int rc = tsc_codec_decode(m, &f, v, &node, &fault);
    if (rc != TSC_CODEC_OK) {
        refused(rc, &fault);
        return;
    }
    printf("ok %s %u", m->name, node);
    for (unsigned i = 0; i < m->n_signals; i++) {
        printf(" %.9g", (double)v[i]);
    }
    printf("\n");
}

int main(void)
{
    char line[512];
    while (fgets(line, sizeof line, stdin) != NULL) {
        char *save = NULL;
        const char *verb = strtok_r(line, " \n", &save);
        if (verb != NULL && strcmp(verb, "encode") == 0) {
            do_encode(save);
        } else if (verb != NULL && strcmp(verb, "decode") == 0) {
            do_decode(save);
        } else {
            printf("error bad request\n");
        }
    }
    return 0;
}
