//! Offscreen rendering with MuJoCo's own renderer (`mjv_*` scene, `mjr_*` OpenGL) in a
//! headless EGL context, on both engines: frames of a model's state as RGB bytes.
//!
//! - [`Renderer`]: one model's scene, OpenGL resources and camera; [`Renderer::render`]
//!   draws the state of a [`Data`] and returns the frame (rows top-down, 3 bytes a pixel);
//! - [`RenderSettings`]: frame size, camera, visual effects, with their defaults;
//! - [`Camera`]: the model's free camera or one of its named cameras.
//!
//! Needs `libEGL.so.1` and a Mesa driver (Debian: `libegl1`, `libegl-mesa0`,
//! `libgl1-mesa-dri`; `scripts/install-deps` installs them). The context is surfaceless
//! (no display, no window), so it works on a headless machine; without a GPU Mesa's
//! software rasterizer draws about 30 frames a second at 320×240 on 2 cores. A renderer
//! belongs to the thread that made it (its OpenGL context is current there): it is not
//! `Send`.
//!
//! ```no_run
//! use apprentice::sim::render::{RenderSettings, Renderer};
//! use apprentice::sim::{Data, Model};
//! let model = Model::from_xml_path("models/pendulum.xml")?;
//! let mut data = Data::new(&model)?;
//! data.forward(&model)?;
//! let mut renderer = Renderer::new(&model, &RenderSettings::default())?;
//! let rgb = renderer.render(&model, &data)?;
//! assert_eq!(rgb.len(), 320 * 240 * 3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod egl;

use std::marker::PhantomData;

use mujoco_sys as ffi;

use super::engine;
use super::{Data, Model, ObjectKind, SimError, State};

/// What can go wrong when rendering.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No EGL library could be loaded.
    #[error(
        "no EGL library could be loaded ({reason}): rendering needs libEGL.so.1 and a Mesa \
         driver (Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri, or \
         scripts/install-deps)"
    )]
    NoEgl {
        /// The loader's message.
        reason: String,
    },
    /// An EGL call failed (no surfaceless platform, no suitable config, no desktop OpenGL).
    #[error(
        "{call} failed: {reason} (headless rendering needs Mesa's EGL with the surfaceless platform)"
    )]
    Egl {
        /// The EGL call.
        call: &'static str,
        /// EGL's error.
        reason: String,
    },
    /// MuJoCo's renderer reported an error (no OpenGL 1.5, no framebuffer object, …).
    #[error("MuJoCo's {call} failed: {message}")]
    Engine {
        /// The MuJoCo call.
        call: &'static str,
        /// MuJoCo's message.
        message: String,
    },
    /// The model has no camera of that name.
    #[error("the model has no camera named {name:?} (its cameras: {available}; or `free`)")]
    UnknownCamera {
        /// The name asked for.
        name: String,
        /// The model's camera names, comma-separated (`none` if it has none).
        available: String,
    },
    /// A frame size out of range.
    #[error("frame size {width}×{height} is out of range (each side 16 to 4096 pixels)")]
    Size {
        /// Requested width (pixels).
        width: usize,
        /// Requested height (pixels).
        height: usize,
    },
    /// The offscreen buffer MuJoCo made is smaller than the frame.
    #[error(
        "MuJoCo made a {got_width}×{got_height} offscreen buffer, the frame needs {width}×{height}"
    )]
    Buffer {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
        /// The buffer's width.
        got_width: usize,
        /// The buffer's height.
        got_height: usize,
    },
    /// The state could not be set up for drawing.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// Which camera draws the frame.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Camera {
    /// The model's first camera (`<camera>` in the MJCF) if it has one, else the free camera.
    #[default]
    Auto,
    /// The model's free camera: looking at the centre of the model from its
    /// `<visual><global azimuth elevation>` at a distance of 1.5 × its extent (MuJoCo's
    /// default free camera).
    Free,
    /// A camera of the model, by name (`<camera name="…">`).
    Named(String),
}

impl std::str::FromStr for Camera {
    type Err = std::convert::Infallible;

    /// `auto` and `free` (any case) are those cameras; any other text names a camera of the
    /// model.
    fn from_str(s: &str) -> Result<Camera, Self::Err> {
        Ok(if s.eq_ignore_ascii_case("free") {
            Camera::Free
        } else if s.eq_ignore_ascii_case("auto") {
            Camera::Auto
        } else {
            Camera::Named(s.to_string())
        })
    }
}

/// How frames are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    /// Frame width in pixels (16 to 4096; default 320).
    pub width: usize,
    /// Frame height in pixels (16 to 4096; default 240).
    pub height: usize,
    /// The camera (default: [`Camera::Auto`]).
    pub camera: Camera,
    /// Shadows, reflections and the skybox (default off: about 3× cheaper with Mesa's
    /// software rasterizer).
    pub effects: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 320,
            height: 240,
            camera: Camera::Auto,
            effects: false,
        }
    }
}

impl RenderSettings {
    /// Checks the frame size.
    ///
    /// Errors: [`RenderError::Size`] if a side is outside 16 to 4096 pixels.
    pub fn validate(&self) -> Result<(), RenderError> {
        let ok = |v: usize| (16..=4096).contains(&v);
        if ok(self.width) && ok(self.height) {
            Ok(())
        } else {
            Err(RenderError::Size {
                width: self.width,
                height: self.height,
            })
        }
    }
}

/// One model's renderer: its EGL context, MuJoCo scene and OpenGL resources, camera and
/// frame buffers. Not `Send`: its OpenGL context is current on the thread that made it.
pub struct Renderer {
    model: Model,
    data: Data,
    state: State,
    scene: Box<ffi::mjvScene>,
    context: Box<ffi::mjrContext>,
    option: ffi::mjvOption,
    camera: ffi::mjvCamera,
    width: usize,
    height: usize,
    bottom_up: Vec<u8>,
    frame: Vec<u8>,
    egl: egl::Headless,
    _not_send: PhantomData<*const ()>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("model", &self.model.source())
            .field("width", &self.width)
            .field("height", &self.height)
            .finish_non_exhaustive()
    }
}

impl Renderer {
    /// A renderer for `model` (and for edited copies of it with the same geometry: the
    /// ADROIT tasks move their targets per episode): creates the EGL context, a copy of the
    /// model whose offscreen buffer fits the frame, the scene, the OpenGL resources (meshes,
    /// textures) and the camera.
    ///
    /// Errors: [`RenderError::Size`], [`RenderError::NoEgl`], [`RenderError::Egl`],
    /// [`RenderError::Engine`] (MuJoCo could not make its context: no OpenGL 1.5 or no
    /// framebuffer objects), [`RenderError::UnknownCamera`], [`RenderError::Buffer`].
    pub fn new(model: &Model, settings: &RenderSettings) -> Result<Renderer, RenderError> {
        settings.validate()?;
        let (width, height) = (settings.width, settings.height);
        let camera_id = match &settings.camera {
            Camera::Free => None,
            Camera::Auto => (model.sizes().ncam > 0).then_some(0),
            Camera::Named(name) => Some(model.id(ObjectKind::Camera, name).map_err(|_| {
                let names: Vec<String> = (0..model.sizes().ncam)
                    .filter_map(|i| model.name(ObjectKind::Camera, i))
                    .map(str::to_string)
                    .collect();
                RenderError::UnknownCamera {
                    name: name.clone(),
                    available: if names.is_empty() {
                        "none".into()
                    } else {
                        names.join(", ")
                    },
                }
            })?),
        };
        let egl = egl::Headless::new()?;
        let mut copy = model.try_clone()?;
        {
            // SAFETY: `copy` is our own model; no Data or other reference uses it yet.
            let m = unsafe { &mut *copy.raw_mut() };
            m.vis.global.offwidth = m.vis.global.offwidth.max(width as i32);
            m.vis.global.offheight = m.vis.global.offheight.max(height as i32);
        }
        let data = Data::new(&copy)?;
        let state = data.state();
        // SAFETY: both structs are plain C data for which all-zero bytes are valid (null
        // pointers, zero sizes); mjv_defaultScene / mjr_defaultContext then set them up as
        // MuJoCo documents.
        let mut scene: Box<ffi::mjvScene> = Box::new(unsafe { std::mem::zeroed() });
        let mut context: Box<ffi::mjrContext> = Box::new(unsafe { std::mem::zeroed() });
        // SAFETY: valid, exclusively owned pointers to the structs above.
        unsafe {
            ffi::mjv_defaultScene(&mut *scene);
            ffi::mjr_defaultContext(&mut *context);
        }
        let max_geoms = (2 * copy.sizes().ngeom + 1000) as i32;
        // SAFETY: `copy` is a valid model and `scene` a default scene; the shim traps
        // MuJoCo's errors.
        let made = unsafe { ffi::apx_make_scene(copy.raw(), &mut *scene, max_geoms) };
        let mut renderer = Renderer {
            model: copy,
            data,
            state,
            scene,
            context,
            // SAFETY: both are plain C structs that the default functions below fill in.
            option: unsafe { std::mem::zeroed() },
            camera: unsafe { std::mem::zeroed() },
            width,
            height,
            bottom_up: vec![0; width * height * 3],
            frame: vec![0; width * height * 3],
            egl,
            _not_send: PhantomData,
        };
        engine::check(made, "mjv_makeScene").map_err(engine_error)?;
        // SAFETY: the EGL context is current on this thread (Headless::new made it so), the
        // model is valid and the context struct is a default one; the shim traps errors.
        let code = unsafe {
            ffi::apx_render_make_context(
                renderer.model.raw(),
                &mut *renderer.context,
                ffi::mjFONTSCALE_100 as i32,
            )
        };
        engine::check(code, "mjr_makeContext").map_err(engine_error)?;
        let (got_width, got_height) = (
            renderer.context.offWidth.max(0) as usize,
            renderer.context.offHeight.max(0) as usize,
        );
        if got_width < width || got_height < height {
            return Err(RenderError::Buffer {
                width,
                height,
                got_width,
                got_height,
            });
        }
        // SAFETY: valid pointers to the option and camera structs and the model.
        unsafe {
            ffi::mjv_defaultOption(&mut renderer.option);
            ffi::mjv_defaultFreeCamera(renderer.model.raw(), &mut renderer.camera);
        }
        if let Some(id) = camera_id {
            renderer.camera.type_ = ffi::mjCAMERA_FIXED as i32;
            renderer.camera.fixedcamid = id as i32;
        }
        if !settings.effects {
            for flag in [ffi::mjRND_SHADOW, ffi::mjRND_REFLECTION, ffi::mjRND_SKYBOX] {
                renderer.scene.flags[flag as usize] = 0;
            }
        }
        Ok(renderer)
    }

    /// Frame width (pixels).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height (pixels).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Draws the state held by `data` (of `model`, or of the model the renderer was made
    /// for) and returns the frame: width × height RGB pixels, 3 bytes each, rows top-down.
    /// `data` is not changed: its state is copied into the renderer's own, whose positions
    /// are then propagated (`mj_forward`).
    ///
    /// Errors: [`RenderError::Sim`] if `data` is not of a model with this one's sizes or the
    /// state cannot be propagated; [`RenderError::Egl`], [`RenderError::Engine`].
    pub fn render(&mut self, model: &Model, data: &Data) -> Result<&[u8], RenderError> {
        data.save_state(&mut self.state);
        self.draw(model)
    }

    /// Draws a saved state (of `model`); as [`Renderer::render`].
    pub fn render_state(&mut self, model: &Model, state: &State) -> Result<&[u8], RenderError> {
        self.state.copy_from(state);
        self.draw(model)
    }

    fn draw(&mut self, model: &Model) -> Result<&[u8], RenderError> {
        self.data.restore_state(model, &self.state)?;
        self.data.forward(model)?;
        self.egl.make_current()?;
        // SAFETY: the context is current on this thread; model, data, option, camera, scene
        // and context are valid and ours (data was made for a model of the same sizes, which
        // restore_state checked); `bottom_up` holds 3·width·height bytes and the offscreen
        // buffer is at least width × height (checked in new). The shim traps errors.
        let code = unsafe {
            ffi::apx_render_frame(
                model.raw(),
                self.data.raw_mut(),
                &self.option,
                &mut self.camera,
                &mut *self.scene,
                &*self.context,
                self.width as i32,
                self.height as i32,
                self.bottom_up.as_mut_ptr(),
            )
        };
        engine::check(code, "mjr_render").map_err(engine_error)?;
        let row = self.width * 3;
        for (y, out) in self.frame.chunks_exact_mut(row).enumerate() {
            let src = (self.height - 1 - y) * row;
            out.copy_from_slice(&self.bottom_up[src..src + row]);
        }
        Ok(&self.frame)
    }
}

fn engine_error(e: SimError) -> RenderError {
    match e {
        SimError::Engine { call, message } => RenderError::Engine { call, message },
        other => RenderError::Sim(other),
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // The OpenGL resources are freed with their context current; the EGL context itself
        // is destroyed after (the `egl` field drops last but one).
        let _ = self.egl.make_current();
        // SAFETY: both structs were set up by MuJoCo (or are default ones, which the free
        // functions accept) and are freed once.
        unsafe {
            ffi::mjr_freeContext(&mut *self.context);
            ffi::mjv_freeScene(&mut *self.scene);
        }
    }
}
