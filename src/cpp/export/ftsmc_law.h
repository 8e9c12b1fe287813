/* ftsmc_law.h: one control law of ftsmc, with its gains and its arm's nominal model, as a C library.
 *
 * Written by `ftsmc export` (see docs/export.md). The library holds one law (its kind, gains, the arm it was
 * exported for and the checks it passed are in the manifest.json beside it, and in ftsmc_law_describe()).
 * The law's compiled code is the numba kernel ftsmc simulates, compiled from the same LLVM IR; the nominal
 * model terms it needs (M0, C0, C0 q' + G0, G0) and, for an acceleration-form law, the torque
 * tau = rnea0(q, q', a_cmd) come from Pinocchio's C++ API (libpinocchio_default).
 *
 * Memory: every buffer is allocated by ftsmc_law_create; no other call allocates, locks or blocks, so
 * ftsmc_law_step may be called from a real-time thread (a libfranka callback, a ros2_control update()).
 * A handle is not thread-safe: one thread per handle (several handles may run on several threads).
 *
 * Units: joint angles [rad], velocities [rad/s], accelerations [rad/s^2], torques [N m], time [s]; arrays
 * of nv doubles in the joint order of the manifest ("joints"), the order of the arm's velocity vector.
 *
 * Status: every call returns FTSMC_LAW_OK (0) or one of the error codes below; ftsmc_law_status_string()
 * names each. The ABI is versioned: a program built against FTSMC_LAW_ABI_VERSION checks
 * ftsmc_law_abi_version() at run time.
 */
#ifndef FTSMC_LAW_H
#define FTSMC_LAW_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__)
#define FTSMC_LAW_API __attribute__((visibility("default")))
#else
#define FTSMC_LAW_API
#endif

/* the version of this header's ABI: a change of any signature or meaning below changes it */
#define FTSMC_LAW_ABI_VERSION 1

typedef struct ftsmc_law ftsmc_law; /* opaque handle */

enum ftsmc_law_status {
  FTSMC_LAW_OK = 0,
  FTSMC_LAW_E_ARGUMENT = 1,        /* a null pointer, a size or a value out of its range */
  FTSMC_LAW_E_MODEL = 2,           /* the model file is missing, unreadable, or not the arm the law was exported for */
  FTSMC_LAW_E_MEMORY = 3,          /* create could not allocate */
  FTSMC_LAW_E_INPUT_NONFINITE = 4, /* a non-finite t, q, q', qd, qd' or qd'' (the safe torque was written) */
  FTSMC_LAW_E_TIME = 5,            /* t did not increase since the last step (the safe torque was written) */
  FTSMC_LAW_E_KERNEL = 6,          /* the law's code raised (e.g. a singular nominal mass matrix) */
  FTSMC_LAW_E_OUTPUT_NONFINITE = 7, /* the law gave a non-finite torque or state rate (the safe torque was written) */
  FTSMC_LAW_E_PARAMETER = 8        /* an unknown parameter, one that cannot be set after export, or out of range */
};

/* what the safety layer did at the last ftsmc_law_step (a bit mask, ftsmc_law_flags) */
enum ftsmc_law_flag {
  FTSMC_LAW_TORQUE_CLIPPED = 1,  /* a joint's torque was clipped at its effort limit */
  FTSMC_LAW_RATE_LIMITED = 2,    /* a joint's torque change was limited by the torque-rate limit */
  FTSMC_LAW_STATE_HELD = 4,      /* a controller state was held at a bound the law declares */
  FTSMC_LAW_SAFE_TORQUE = 8      /* the torque written is the safe torque (an error code was returned) */
};

/* the ABI version the library was built with (FTSMC_LAW_ABI_VERSION of its header) */
FTSMC_LAW_API int ftsmc_law_abi_version(void);

/* the library's description: the manifest's law, gains, arm and model hash, as JSON (static storage) */
FTSMC_LAW_API const char* ftsmc_law_describe(void);

/* a name for a status code (static storage) */
FTSMC_LAW_API const char* ftsmc_law_status_string(int status);

/* Create a handle from the model file the export wrote (model.txt: Pinocchio's text serialization of the
 * nominal model), or from the copy of it built into the library when model_path is NULL. The file must be the
 * model the law was exported for (its hash is checked): FTSMC_LAW_E_MODEL otherwise. All memory is
 * allocated here. *out is set to the handle, or to NULL on error. */
FTSMC_LAW_API int ftsmc_law_create(const char* model_path, ftsmc_law** out);

/* Free a handle. NULL, a handle destroyed already and a pointer this library never made are each a no-op
 * (a second destroy of one handle is the common misuse: it frees nothing twice); a handle must not be used
 * once destroyed, nor destroyed while another thread calls it. */
FTSMC_LAW_API void ftsmc_law_destroy(ftsmc_law* h);

/* Sizes: nv joints, n_states controller states (adaptive gains, integrators), n_params parameters. */
FTSMC_LAW_API int ftsmc_law_sizes(const ftsmc_law* h, int64_t* nv, int64_t* n_states, int64_t* n_params);

/* The law once, at one instant, with the states given explicitly and no safety layer: the same numbers as
 * ftsmc's Controller.step (y = [q, q', x_c] of 2 nv + n_states values, r = [qd, qd', qd''] of 3 nv values, row
 * after row), out = [tau, s, x_c'] (2 nv + n_states values: the torque, the sliding variable, the rates of
 * the states). Holds no state: the caller integrates x_c. FTSMC_LAW_E_KERNEL if the law's code raised. */
FTSMC_LAW_API int ftsmc_law_eval(ftsmc_law* h, double t, const double* y, const double* r, double* out);

/* The law in a fixed-rate loop, its states held inside (integrated at the call's period), and the safety
 * layer on: write the torque to apply now into tau_out (nv values).
 *
 * - The first step after create or ftsmc_law_reset starts the law at this call's inputs: x_c = x_c(t0) as
 *   the law defines it from (t, q, q', qd, qd', qd''), as ftsmc's simulate starts it.
 * - Every later step first advances the states over the time since the last step at the rates the last
 *   step computed (x_c += (t - t_last) x_c'), as ftsmc's zero-order-hold loop does, holds them at the
 *   bounds the law declares, then evaluates the law at (t, q, q', x_c). t must increase.
 * - The torque is clipped at each joint's effort limit, then, when a torque-rate limit is set
 *   (ftsmc_law_set_rate_limit), changes by at most rate * (t - t_last) per joint from the last torque
 *   written (from zero, over the exported period, at the first step).
 * - Non-finite inputs, a non-increasing t, a raised kernel or a non-finite result: an error code is
 *   returned, the states are left as they were, and tau_out holds the safe torque: the last torque
 *   written by a successful step (zero before the first), which a robot's own stop logic can act on.
 * ftsmc_law_flags() says what the safety layer did. */
FTSMC_LAW_API int ftsmc_law_step(ftsmc_law* h, double t, const double* q, const double* dq, const double* qd,
                                 const double* dqd, const double* ddqd, double* tau_out);

/* x_c(t0), the states the law starts with at (t0, q0, q0', qd0, qd0', qd0'') (n_states values), as the
 * first ftsmc_law_step starts them (ftsmc's Controller.initial_state, affine in the start). */
FTSMC_LAW_API int ftsmc_law_initial_state(const ftsmc_law* h, double t0, const double* q0, const double* dq0,
                                          const double* qd0, const double* dqd0, const double* ddqd0, double* x_c);

/* What the safety layer did at the last step (ftsmc_law_flag bits). */
FTSMC_LAW_API int ftsmc_law_flags(const ftsmc_law* h);

/* Forget the run: the next step starts the law again (its states, time and last torque). */
FTSMC_LAW_API int ftsmc_law_reset(ftsmc_law* h);

/* Read the controller states x_c (n_states values) and the sliding variable s (nv values) of the last step. */
FTSMC_LAW_API int ftsmc_law_get_state(const ftsmc_law* h, double* x_c, double* s);

/* Set the controller states (n_states values, each within the bounds the law declares, else
 * FTSMC_LAW_E_ARGUMENT): the next step evaluates the law at them, at any t, and advances from there. */
FTSMC_LAW_API int ftsmc_law_set_state(ftsmc_law* h, const double* x_c);

/* Number, names and values of the parameters (in the order of the law's parameter fields). */
FTSMC_LAW_API const char* ftsmc_law_param_name(int64_t index);
FTSMC_LAW_API int ftsmc_law_get_param(const ftsmc_law* h, const char* name, double* value);

/* Set one parameter: only those the manifest lists as "settable" (a gain no other value is derived from),
 * within its allowed range; FTSMC_LAW_E_PARAMETER otherwise (the value is unchanged). */
FTSMC_LAW_API int ftsmc_law_set_param(ftsmc_law* h, const char* name, double value);

/* The torque-rate limit [N m/s] per joint (0: none; libfranka's is 1000), set for every joint. */
FTSMC_LAW_API int ftsmc_law_set_rate_limit(ftsmc_law* h, double rate);

#ifdef __cplusplus
}
#endif

#endif /* FTSMC_LAW_H */
