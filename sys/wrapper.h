#include <mujoco/mujoco.h>
#include "shim.h"
