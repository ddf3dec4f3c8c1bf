// apprentice's C shim over MuJoCo (2.2.2 from Debian, or 4.0.x from the PyPI wheel): engine
// errors become return codes instead of exit(1), and the API differences between the two
// engines are absorbed here (loading from a string, warning kinds, size fingerprints, the split
// step, engine-specific state).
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

// 1 when built against MuJoCo 4.x, 0 for 2.2.x.
int apx_engine_major(void);

// Compiles an MJCF model from memory (the string need not be NUL-terminated). Returns NULL and
// writes MuJoCo's message into `error` on failure.
mjModel* apx_load_xml_string(const char* xml, int len, char* error, int error_sz);

// A fingerprint of every size field of the model (the layout of an mjData made for it).
unsigned long long apx_model_layout(const mjModel* m);

// The warning counters of d in a fixed, engine-independent order: inertia, contact full,
// constraint full, visual geoms full (always 0 on 4.x), bad qpos, bad qvel, bad qacc, bad ctrl.
void apx_data_warnings(const mjData* d, int out[8]);

// Sets the counters of the bad-state warnings (bad qpos, qvel, qacc, ctrl) to 0. MuJoCo 2.2.2
// resets the data on a bad state and then sets the counter to 1, so a second instability
// after a first one leaves the counter at 1: clearing it after each one keeps every later one
// visible.
void apx_data_clear_instability(mjData* d);

// 1 if apx_step_begin + apx_step_finish reproduce mj_step for this model's integrator.
int apx_step_split_supported(const mjModel* m);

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

// Kinematics only: mj_kinematics then mj_comPos (body, geom and site poses, subtree centres of
// mass), for residuals that read nothing else.
int apx_kinematics(const mjModel* m, mjData* d);

// For each dof j, the id of the root body of its kinematic tree (the ancestor that is a child
// of the world): out[j] = body_rootid[dof_bodyid[j]].
void apx_dof_roots(const mjModel* m, int* out);

// 0 if the model has parts that couple kinematic trees outside constraint rows, actuators and
// tendons (MuJoCo 4: flexes, plugins); 1 otherwise.
int apx_trees_separable(const mjModel* m);

// Joins, in the union-find forest `parent` over kinematic trees (parent[t] == t for a root;
// tree[j] the tree of dof j), every pair of trees that d's current stage results couple: a
// constraint row (efc_J), an actuator moment or a tendon Jacobian row with non-zeros in both.
// Reads only; d must hold the results of a position stage.
void apx_join_coupled_trees(const mjModel* m, const mjData* d, const int* tree, int* parent);

// Rendering (the caller has made an OpenGL context current on this thread, e.g. EGL):
// mjr_makeContext for m at `fontscale` (mjtFontScale), then mjr_setBuffer(mjFB_OFFSCREEN).
// The offscreen buffer is m->vis.global.offwidth × offheight.
int apx_render_make_context(const mjModel* m, mjrContext* con, int fontscale);
// mjv_updateScene (all categories, no perturbation), mjr_render into the viewport (0, 0,
// width, height) of the offscreen buffer and mjr_readPixels into rgb (3·width·height bytes,
// rows bottom-up, as OpenGL reads them).
int apx_render_frame(const mjModel* m, mjData* d, const mjvOption* opt, mjvCamera* cam,
                     mjvScene* scn, const mjrContext* con, int width, int height,
                     unsigned char* rgb);
// mjv_makeScene with room for maxgeom geoms.
int apx_make_scene(const mjModel* m, mjvScene* scn, int maxgeom);

#endif  // APPRENTICE_MUJOCO_SHIM_H_
