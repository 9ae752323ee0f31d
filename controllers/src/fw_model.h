/* The model API of fmi2_framework.c: what a model implements, and nothing more.
 *
 * The framework is generic FMI 2.0 Co-Simulation glue (state machine, variable access through the
 * generated value-reference table, FMU state snapshots, logging). A model provides its struct type
 * (config.h names it FW_MODEL, generated from the model's variables file) and these five functions;
 * the framework never touches the model's fields except through the table and FW_STRUCTURE.
 * Time is kept by the model as an integer step count (fw_elapsed).
 */
#ifndef FW_MODEL_H
#define FW_MODEL_H

#include <stddef.h>

/* How a model reports an event while logging is on (the logEvents category); ctx is opaque. */
typedef void (*fw_event_fn)(void *ctx, const char *fmt, ...);

/* 0 if the parameters are usable; otherwise a message naming the offending parameter in msg, nonzero. */
int fw_check_parameters(const FW_MODEL *m, char *msg, size_t msg_len);

/* The state and outputs at t = 0 from the parameters (called at fmi2ExitInitializationMode, and in
 * initialization mode whenever an output is read after a parameter changed). */
void fw_initialize(FW_MODEL *m);

/* One communication step of h seconds with the inputs set; event (may be NULL) reports events. */
void fw_do_step(FW_MODEL *m, double h, fw_event_fn event, void *ctx);

/* Recompute the outputs from the state after a tunable parameter changed between steps. */
void fw_update_outputs(FW_MODEL *m);

/* Seconds since initialization (an integer step count times h, never an accumulated float). */
double fw_elapsed(const FW_MODEL *m);

#endif
