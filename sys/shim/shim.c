// See shim.h. The longjmp only crosses C frames of MuJoCo's engine (plain C, no destructors):
// the setjmp frame is always one of the apx_* functions below, never Rust code.
#include "shim.h"

#include <mujoco/mjxmacro.h>

#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define APX_MUJOCO4 (mjVERSION_HEADER >= 4000000)

#if !APX_MUJOCO4
// Exported by libmujoco 2.2.2 but missing from its public header (public from 2.3.3 on).
extern void mj_implicit(const mjModel* m, mjData* d);
#endif

#define APX_MSG_SIZE 1024

static _Thread_local jmp_buf* apx_trap = NULL;
static _Thread_local char apx_error_msg[APX_MSG_SIZE];
static _Thread_local char apx_warning_msg[APX_MSG_SIZE];
static _Thread_local unsigned long apx_warnings = 0;

static void apx_copy_msg(char* dst, const char* msg) {
  if (!msg) msg = "(no message)";
  strncpy(dst, msg, APX_MSG_SIZE - 1);
  dst[APX_MSG_SIZE - 1] = '\0';
}

static void apx_error_handler(const char* msg) {
  apx_copy_msg(apx_error_msg, msg);
  if (apx_trap) {
    longjmp(*apx_trap, 1);
  }
  // An engine error outside any apx_* wrapper: there is nowhere safe to return to.
  fprintf(stderr, "apprentice: fatal MuJoCo error outside a trapped call: %s\n", apx_error_msg);
  abort();
}

static void apx_warning_handler(const char* msg) {
  apx_copy_msg(apx_warning_msg, msg);
  apx_warnings++;
}

void apx_install_handlers(void) {
  mju_user_error = apx_error_handler;
  mju_user_warning = apx_warning_handler;
}

const char* apx_last_error(void) { return apx_error_msg; }
unsigned long apx_warning_count(void) { return apx_warnings; }
const char* apx_last_warning(void) { return apx_warning_msg; }

// Runs STMT under the thread-local trap; returns APX_ERROR if the engine called mju_error.
#define APX_TRAPPED(STMT)              \
  do {                                 \
    jmp_buf env;                       \
    jmp_buf* previous = apx_trap;      \
    if (setjmp(env) != 0) {            \
      apx_trap = previous;             \
      return APX_ERROR;                \
    }                                  \
    apx_trap = &env;                   \
    apx_error_msg[0] = '\0';           \
    STMT;                              \
    apx_trap = previous;               \
    return APX_OK;                     \
  } while (0)

int apx_engine_major(void) { return APX_MUJOCO4 ? 4 : 2; }

static const char apx_inline_name[] = "apprentice_inline_model.xml";

mjModel* apx_load_xml_string(const char* xml, int len, char* error, int error_sz) {
#if APX_MUJOCO4
  mjVFS vfs;
  mj_defaultVFS(&vfs);
  if (mj_addBufferVFS(&vfs, apx_inline_name, xml, len) != 0) {
    snprintf(error, error_sz, "could not create the in-memory file");
    mj_deleteVFS(&vfs);
    return NULL;
  }
  mjModel* m = mj_loadXML(apx_inline_name, &vfs, error, error_sz);
  mj_deleteVFS(&vfs);
  return m;
#else
  // mjVFS is about 2 MB in 2.2.2: never on the stack.
  mjVFS* vfs = (mjVFS*)calloc(1, sizeof(mjVFS));
  if (!vfs) {
    snprintf(error, error_sz, "out of memory");
    return NULL;
  }
  mj_defaultVFS(vfs);
  mjModel* m = NULL;
  if (mj_makeEmptyFileVFS(vfs, apx_inline_name, len) != 0) {
    snprintf(error, error_sz, "could not create the in-memory file");
  } else {
    int index = mj_findFileVFS(vfs, apx_inline_name);
    memcpy(vfs->filedata[index], xml, (size_t)len);
    m = mj_loadXML(apx_inline_name, vfs, error, error_sz);
  }
  mj_deleteVFS(vfs);
  free(vfs);
  return m;
#endif
}

unsigned long long apx_model_layout(const mjModel* m) {
  unsigned long long h = 1469598103934665603ULL;
#define X(name)                                 \
  h ^= (unsigned long long)(long long)m->name;   \
  h *= 1099511628211ULL;
#if APX_MUJOCO4
  MJMODEL_SIZES
#else
  MJMODEL_INTS
#endif
#undef X
  return h;
}

void apx_data_warnings(const mjData* d, int out[8]) {
  out[0] = d->warning[mjWARN_INERTIA].number;
  out[1] = d->warning[mjWARN_CONTACTFULL].number;
  out[2] = d->warning[mjWARN_CNSTRFULL].number;
#if APX_MUJOCO4
  out[3] = 0;
#else
  out[3] = d->warning[mjWARN_VGEOMFULL].number;
#endif
  out[4] = d->warning[mjWARN_BADQPOS].number;
  out[5] = d->warning[mjWARN_BADQVEL].number;
  out[6] = d->warning[mjWARN_BADQACC].number;
  out[7] = d->warning[mjWARN_BADCTRL].number;
}

void apx_data_clear_instability(mjData* d) {
  d->warning[mjWARN_BADQPOS].number = 0;
  d->warning[mjWARN_BADQVEL].number = 0;
  d->warning[mjWARN_BADQACC].number = 0;
  d->warning[mjWARN_BADCTRL].number = 0;
}

int apx_step_split_supported(const mjModel* m) {
  switch (m->opt.integrator) {
    case mjINT_EULER:
    case mjINT_RK4:
    case mjINT_IMPLICIT:
#if APX_MUJOCO4
    case mjINT_IMPLICITFAST:
#endif
      return 1;
    default:
      return 0;
  }
}

int apx_make_data(const mjModel* m, mjData** out) {
  *out = NULL;
  APX_TRAPPED(*out = mj_makeData(m));
}

int apx_copy_model(const mjModel* src, mjModel** out) {
  *out = NULL;
  APX_TRAPPED(*out = mj_copyModel(NULL, src));
}

int apx_copy_data(mjData* dest, const mjModel* m, const mjData* src) {
  APX_TRAPPED(mj_copyData(dest, m, src));
}

int apx_reset_data(const mjModel* m, mjData* d) { APX_TRAPPED(mj_resetData(m, d)); }

int apx_reset_data_keyframe(const mjModel* m, mjData* d, int key) {
  APX_TRAPPED(mj_resetDataKeyframe(m, d, key));
}

int apx_step(const mjModel* m, mjData* d) { APX_TRAPPED(mj_step(m, d)); }

static int apx_bad_count(const mjData* d) {
  return d->warning[mjWARN_BADQPOS].number + d->warning[mjWARN_BADQVEL].number +
         d->warning[mjWARN_BADQACC].number + d->warning[mjWARN_BADCTRL].number;
}

static void apx_step_n_body(const mjModel* m, mjData* d, int n) {
  apx_data_clear_instability(d);
  for (int i = 0; i < n; i++) {
    mj_step(m, d);
    if (apx_bad_count(d) != 0) break;
  }
}

int apx_step_n(const mjModel* m, mjData* d, int n) { APX_TRAPPED(apx_step_n_body(m, d, n)); }

int apx_step1(const mjModel* m, mjData* d) { APX_TRAPPED(mj_step1(m, d)); }
int apx_step2(const mjModel* m, mjData* d) { APX_TRAPPED(mj_step2(m, d)); }
int apx_forward(const mjModel* m, mjData* d) { APX_TRAPPED(mj_forward(m, d)); }

int apx_forward_skip(const mjModel* m, mjData* d, int skipstage, int skipsensor) {
  APX_TRAPPED(mj_forwardSkip(m, d, skipstage, skipsensor));
}

static void apx_step_begin_body(const mjModel* m, mjData* d, int skipstage, int skipsensor) {
  mj_checkPos(m, d);
  mj_checkVel(m, d);
  mj_forwardSkip(m, d, skipstage, skipsensor);
}

int apx_step_begin(const mjModel* m, mjData* d, int skipstage, int skipsensor) {
  APX_TRAPPED(apx_step_begin_body(m, d, skipstage, skipsensor));
}

static void apx_step_finish_body(const mjModel* m, mjData* d) {
  mj_checkAcc(m, d);
  if (mjENABLED(mjENBL_FWDINV)) {
    mj_compareFwdInv(m, d);
  }
  switch (m->opt.integrator) {
    case mjINT_RK4:
      mj_RungeKutta(m, d, 4);
      break;
    case mjINT_IMPLICIT:
#if APX_MUJOCO4
    case mjINT_IMPLICITFAST:
#endif
      mj_implicit(m, d);
      break;
    default:
      mj_Euler(m, d);
      break;
  }
}

int apx_step_finish(const mjModel* m, mjData* d) { APX_TRAPPED(apx_step_finish_body(m, d)); }

int apx_transition_fd(const mjModel* m, mjData* d, mjtNum eps, mjtByte centered, mjtNum* A,
                      mjtNum* B, mjtNum* C, mjtNum* D) {
  APX_TRAPPED(mjd_transitionFD(m, d, eps, centered, A, B, C, D));
}

int apx_kinematics(const mjModel* m, mjData* d) {
  APX_TRAPPED({
    mj_kinematics(m, d);
    mj_comPos(m, d);
  });
}

void apx_dof_roots(const mjModel* m, int* out) {
  for (int j = 0; j < m->nv; j++) {
    out[j] = m->body_rootid[m->dof_bodyid[j]];
  }
}

int apx_trees_separable(const mjModel* m) {
#if APX_MUJOCO4
  return m->nflex == 0 && m->nplugin == 0;
#else
  (void)m;
  return 1;
#endif
}

static int apx_find(int* parent, int t) {
  while (parent[t] != t) {
    parent[t] = parent[parent[t]];
    t = parent[t];
  }
  return t;
}

// Joins the trees of the non-zero entries of one row: dense (cols == NULL, n entries) or
// sparse (column indices cols[0..n]).
static void apx_join_row(const mjtNum* values, const int* cols, int n, const int* tree,
                         int* parent) {
  int first = -1;
  for (int i = 0; i < n; i++) {
    if (values[i] == 0) continue;
    int root = apx_find(parent, tree[cols ? cols[i] : i]);
    if (first < 0) {
      first = root;
    } else if (root != first) {
      parent[root] = first;
    }
  }
}

void apx_join_coupled_trees(const mjModel* m, const mjData* d, const int* tree, int* parent) {
  int nv = m->nv;
  // Constraint rows.
  if (mj_isSparse(m)) {
    for (int r = 0; r < d->nefc; r++) {
      int adr = d->efc_J_rowadr[r];
      apx_join_row(d->efc_J + adr, d->efc_J_colind + adr, d->efc_J_rownnz[r], tree, parent);
    }
  } else {
    for (int r = 0; r < d->nefc; r++) {
      apx_join_row(d->efc_J + (size_t)r * nv, NULL, nv, tree, parent);
    }
  }
#if APX_MUJOCO4
  // Actuator moments and tendon Jacobians are sparse in MuJoCo 4.
  for (int r = 0; r < m->nout; r++) {
    int adr = d->moment_rowadr[r];
    apx_join_row(d->actuator_moment + adr, d->moment_colind + adr, d->moment_rownnz[r], tree,
                 parent);
  }
  for (int r = 0; r < m->ntendon; r++) {
    int adr = m->ten_J_rowadr[r];
    apx_join_row(d->ten_J + adr, m->ten_J_colind + adr, m->ten_J_rownnz[r], tree, parent);
  }
#else
  for (int r = 0; r < m->nu; r++) {
    apx_join_row(d->actuator_moment + (size_t)r * nv, NULL, nv, tree, parent);
  }
  for (int r = 0; r < m->ntendon; r++) {
    apx_join_row(d->ten_J + (size_t)r * nv, NULL, nv, tree, parent);
  }
#endif
}

static void apx_render_make_context_body(const mjModel* m, mjrContext* con, int fontscale) {
  mjr_makeContext(m, con, fontscale);
  mjr_setBuffer(mjFB_OFFSCREEN, con);
}

int apx_render_make_context(const mjModel* m, mjrContext* con, int fontscale) {
  APX_TRAPPED(apx_render_make_context_body(m, con, fontscale));
}

static void apx_render_frame_body(const mjModel* m, mjData* d, const mjvOption* opt,
                                  mjvCamera* cam, mjvScene* scn, const mjrContext* con,
                                  int width, int height, unsigned char* rgb) {
  mjvPerturb pert;
  mjv_defaultPerturb(&pert);
  mjv_updateScene(m, d, opt, &pert, cam, mjCAT_ALL, scn);
  mjrRect viewport = {0, 0, width, height};
  mjr_render(viewport, scn, con);
  mjr_readPixels(rgb, NULL, viewport, con);
}

int apx_render_frame(const mjModel* m, mjData* d, const mjvOption* opt, mjvCamera* cam,
                     mjvScene* scn, const mjrContext* con, int width, int height,
                     unsigned char* rgb) {
  APX_TRAPPED(apx_render_frame_body(m, d, opt, cam, scn, con, width, height, rgb));
}

int apx_make_scene(const mjModel* m, mjvScene* scn, int maxgeom) {
  APX_TRAPPED(mjv_makeScene(m, scn, maxgeom));
}
