/* The simulator's error codes (tsc_sim_rig.h, tsc_sim.h and tsc-sim's own steps). A function
 * that can fail returns int: 0 (or a non-negative outcome) on success, one of these on
 * failure; each header says which. */
#ifndef TSC_SIM_ERR_H
#define TSC_SIM_ERR_H

typedef enum {
    TSC_SIM_OK = 0,
    TSC_SIM_ENODE = -1,  /* a robot's node refuses its configuration (or its keys) */
    TSC_SIM_EPLANT = -2, /* a robot's simulated base refuses its configuration */
    TSC_SIM_ENOMEM = -3, /* an allocation failed */
    TSC_SIM_EINVAL = -4, /* a robot out of range (node id, count) */
    TSC_SIM_EIO = -5     /* a file could not be opened, read or written */
} tsc_sim_status_t;

#endif
