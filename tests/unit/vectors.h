/* Reader for proto/vectors/tsc_vectors.txt (format described at the top of that file). */
#ifndef TSC_TEST_VECTORS_H
#define TSC_TEST_VECTORS_H

#include "tsc_proto.h"

#define VEC_MAX 256
#define VEC_MAX_VALUES TSC_PROTO_SIGNALS_MAX

typedef enum { VEC_OK, VEC_ROUNDS, VEC_ENCODE_REFUSED, VEC_DECODE_REFUSED } vec_kind_t;

typedef struct {
    int line;
    vec_kind_t kind;
    char message[32];            /* "-" = no message */
    tsc_can_frame_t frame;       /* id/flags/dlc/data (ok, rounds, decode-refused) */
    unsigned node;               /* encode-refused */
    int reason;                  /* TSC_CODEC_E* (refusals) */
    char signal[32];             /* "-" = frame-level */
    int n_values;
    char names[VEC_MAX_VALUES][32];
    double values[VEC_MAX_VALUES];
} vec_t;

/* Reads every vector of path into out[0..cap-1]. Returns the count, or -1 with a
 * message on stderr naming path:line. */
int vec_load(const char *path, vec_t *out, int cap);

/* The vectors file: $TSC_VECTORS or proto/vectors/tsc_vectors.txt. */
const char *vec_path(void);

#endif
