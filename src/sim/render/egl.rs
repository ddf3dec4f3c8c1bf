//! A headless OpenGL context through EGL: Mesa's surfaceless platform (no display, no window;
//! the software rasterizer where there is no GPU), loaded at run time from `libEGL.so.1`, so
//! that a machine without EGL fails with an error that says what to install, not at link time.
//! `APPRENTICE_LIBEGL` names another library to load (a vendor's EGL; or a missing one, to see
//! the error).

use khronos_egl as egl;

use super::RenderError;

/// The environment variable that names the EGL library to load instead of `libEGL.so.1`.
pub(crate) const LIBRARY_VARIABLE: &str = "APPRENTICE_LIBEGL";

/// `EGL_PLATFORM_SURFACELESS_MESA` (EGL_MESA_platform_surfaceless).
const PLATFORM_SURFACELESS_MESA: egl::Enum = 0x31DD;

/// A desktop-OpenGL context made current on the thread that created it (surfaceless: MuJoCo
/// renders into its own framebuffer object).
pub(crate) struct Headless {
    egl: egl::DynamicInstance<egl::EGL1_5>,
    display: egl::Display,
    context: egl::Context,
}

impl std::fmt::Debug for Headless {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Headless").finish_non_exhaustive()
    }
}

fn egl_error(call: &'static str) -> impl Fn(egl::Error) -> RenderError {
    move |e| RenderError::Egl {
        call,
        reason: e.to_string(),
    }
}

impl Headless {
    /// Loads libEGL, opens the surfaceless display, picks an RGBA8 / depth 24 / stencil 8
    /// pbuffer-capable desktop-OpenGL config, creates a context and makes it current.
    ///
    /// Errors: [`RenderError::NoEgl`] (no libEGL.so.1 or no EGL 1.5), [`RenderError::Egl`] (a
    /// call failed: no surfaceless platform, no such config, no desktop OpenGL).
    pub(crate) fn new() -> Result<Headless, RenderError> {
        let library = std::env::var_os(LIBRARY_VARIABLE)
            .unwrap_or_else(|| std::ffi::OsString::from("libEGL.so.1"));
        // SAFETY: the library is the system's EGL implementation (or the one the user names),
        // which provides the EGL API the loader binds by name; load_required_from_filename
        // checks that it provides EGL 1.5.
        let egl =
            unsafe { egl::DynamicInstance::<egl::EGL1_5>::load_required_from_filename(&library) }
                .map_err(|e| RenderError::NoEgl {
                reason: format!("{}: {e}", library.to_string_lossy()),
            })?;
        // SAFETY: the surfaceless platform takes EGL_DEFAULT_DISPLAY (null) as its native
        // display and an empty attribute list.
        let display = unsafe {
            egl.get_platform_display(
                PLATFORM_SURFACELESS_MESA,
                egl::DEFAULT_DISPLAY,
                &[egl::ATTRIB_NONE],
            )
        }
        .map_err(egl_error(
            "eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA)",
        ))?;
        egl.initialize(display)
            .map_err(egl_error("eglInitialize"))?;
        // The surfaceless platform has no window configs: ask for pbuffer support.
        let attributes = [
            egl::SURFACE_TYPE,
            egl::PBUFFER_BIT,
            egl::RED_SIZE,
            8,
            egl::GREEN_SIZE,
            8,
            egl::BLUE_SIZE,
            8,
            egl::ALPHA_SIZE,
            8,
            egl::DEPTH_SIZE,
            24,
            egl::STENCIL_SIZE,
            8,
            egl::RENDERABLE_TYPE,
            egl::OPENGL_BIT,
            egl::NONE,
        ];
        let config = egl
            .choose_first_config(display, &attributes)
            .map_err(egl_error("eglChooseConfig"))?
            .ok_or_else(|| RenderError::Egl {
                call: "eglChooseConfig",
                reason: "no RGBA8 / depth 24 / stencil 8 desktop-OpenGL config".into(),
            })?;
        egl.bind_api(egl::OPENGL_API)
            .map_err(egl_error("eglBindAPI(EGL_OPENGL_API)"))?;
        let context = egl
            .create_context(display, config, None, &[egl::NONE])
            .map_err(egl_error("eglCreateContext"))?;
        let headless = Headless {
            egl,
            display,
            context,
        };
        headless.make_current()?;
        Ok(headless)
    }

    /// Makes the context current on this thread (another renderer may have made its own).
    pub(crate) fn make_current(&self) -> Result<(), RenderError> {
        self.egl
            .make_current(self.display, None, None, Some(self.context))
            .map_err(egl_error("eglMakeCurrent"))
    }
}

impl Drop for Headless {
    fn drop(&mut self) {
        // The display is shared by every context of the process: it is not terminated.
        let _ = self.egl.make_current(self.display, None, None, None);
        let _ = self.egl.destroy_context(self.display, self.context);
    }
}
