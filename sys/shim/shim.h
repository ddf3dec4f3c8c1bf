// apprentice's C shim over MuJoCo 2.2.2: engine errors become return codes instead of exit(1).
//
// Every apx_* entry point that runs engine code sets a thread-local setjmp trap first. The
// process-wide mju_user_error handler installed by apx_install_handlers() copies the message and
// longjmps back to that trap, so the wrapper returns APX_ERROR and the message is available from
// apx_last_error() on the same thread. After an error the mjData must be reset (mj_resetData)
// before it is used again: the jump skips MuJoCo's stack bookkeeping.
#ifndef APPRENTICE_MUJOCO_SHIM_H_
#define APPRENTICE_MUJOCO_SHIM_H_

#include <mujoco/mujoco.h>

#define APX_OK 0
#define APX_ERROR 1

// Installs the error and warning handlers (idempotent; call once before any engine call).
void apx_install_handlers(void);

// The message of the last engine error trapped on this thread ("" if none).
const char* apx_last_error(void);

// Number of engine warnings (mju_warning) seen on this thread since the process started.
unsigned long apx_warning_count(void);

// The text of the last engine warning seen on this thread ("" if none).
const char* apx_last_warning(void);

int apx_make_data(const mjModel* m, mjData** out);
int apx_copy_model(const mjModel* src, mjModel** out);
int apx_copy_data(mjData* dest, const mjModel* m, const mjData* src);
int apx_reset_data(const mjModel* m, mjData* d);
int apx_reset_data_keyframe(const mjModel* m, mjData* d, int key);
int apx_step(const mjModel* m, mjData* d);
// n calls of mj_step; stops early (still returning APX_OK) once the bad-qpos/qvel/qacc warning
// counters of d increase, so the caller sees the instability without running on a reset state.
int apx_step_n(const mjModel* m, mjData* d, int n);
int apx_step1(const mjModel* m, mjData* d);
int apx_step2(const mjModel* m, mjData* d);
int apx_forward(const mjModel* m, mjData* d);
int apx_forward_skip(const mjModel* m, mjData* d, int skipstage, int skipsensor);
// mj_step split in two around the point where the forward dynamics are complete:
// begin = checkPos, checkVel, forwardSkip(skipstage, skipsensor);
// finish = checkAcc, (compareFwdInv if enabled), the model's integrator.
// begin(NONE, 0) followed by finish equals mj_step bit for bit.
int apx_step_begin(const mjModel* m, mjData* d, int skipstage, int skipsensor);
int apx_step_finish(const mjModel* m, mjData* d);
int apx_transition_fd(const mjModel* m, mjData* d, mjtNum eps, mjtByte centered, mjtNum* A,
                      mjtNum* B, mjtNum* C, mjtNum* D);

#endif  // APPRENTICE_MUJOCO_SHIM_H_
