//! `--video`: the flags every command that shows a run has (`plan`, `mpc`, `eval`, the
//! learners' final evaluation), and the [`Recorder`] that renders the simulated system at
//! every k-th control step into a video.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use crate::io::video::{Video, VideoFormat, VideoWriter};
use crate::sim::render::{Camera, RenderSettings, Renderer};
use crate::sim::{Data, Model};

/// Video flags.
#[derive(Args, Debug, Clone, Default, PartialEq)]
pub struct VideoArgs {
    /// Write a video of the run: FILE.mp4 (through ffmpeg; without ffmpeg on the PATH, an
    /// animated GIF beside it, FILE.gif) or FILE.gif. Rendered headless with MuJoCo's
    /// renderer (needs libEGL and Mesa: scripts/install-deps).
    #[arg(long, value_name = "FILE")]
    pub video: Option<PathBuf>,
    /// The video's camera: `auto` (the model's first camera, else the free one), `free` (the
    /// model's free camera) or the name of a camera of the model.
    #[arg(long, value_name = "NAME", default_value = "auto")]
    pub camera: String,
    /// Frame size WIDTHxHEIGHT in pixels (16 to 4096 each; even for MP4).
    #[arg(long, value_name = "WxH", default_value = "320x240", value_parser = parse_size)]
    pub video_size: (usize, usize),
    /// Frames per second of simulated time: a frame every round(control rate / fps) control
    /// steps (so at most the control rate; more than 0, at most 1000).
    #[arg(long, value_name = "FPS", default_value_t = 30.0, value_parser = parse_fps)]
    pub fps: f64,
}

fn parse_size(text: &str) -> Result<(usize, usize), String> {
    let bad = || format!("{text:?}: expected WIDTHxHEIGHT, e.g. 320x240, each 16 to 4096");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (usize, usize) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(16..=4096).contains(&w) || !(16..=4096).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

fn parse_fps(text: &str) -> Result<f64, String> {
    let v: f64 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    if v.is_finite() && v > 0.0 && v <= 1000.0 {
        Ok(v)
    } else {
        Err(format!("{v}: expected more than 0 and at most 1000"))
    }
}

/// Renders every `stride`-th control step of a run into a video.
pub struct Recorder {
    renderer: Renderer,
    writer: VideoWriter,
    stride: usize,
    error: Option<anyhow::Error>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("writer", &self.writer)
            .field("stride", &self.stride)
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// A recorder for `--video` (None without it) of a system whose control step lasts
    /// `control_dt` seconds: the frame stride is round(1 / (control_dt · fps)), at least 1.
    ///
    /// Errors: an unknown camera, no EGL, a bad size, the file cannot be created.
    pub fn start(args: &VideoArgs, model: &Model, control_dt: f64) -> Result<Option<Recorder>> {
        let Some(path) = &args.video else {
            return Ok(None);
        };
        Recorder::to(path, args, model, control_dt).map(Some)
    }

    /// A recorder writing to `path` (else as [`Recorder::start`]).
    pub fn to(path: &Path, args: &VideoArgs, model: &Model, control_dt: f64) -> Result<Recorder> {
        let (width, height) = args.video_size;
        let settings = RenderSettings {
            width,
            height,
            camera: args.camera.parse::<Camera>().unwrap_or_default(),
            effects: false,
        };
        let renderer = Renderer::new(model, &settings).context("--video")?;
        let stride = (1.0 / (control_dt * args.fps)).round().max(1.0) as usize;
        let fps = 1.0 / (control_dt * stride as f64);
        let writer = VideoWriter::create(path, width, height, fps).context("--video")?;
        if writer.format() == VideoFormat::Gif
            && !path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("gif"))
        {
            eprintln!(
                "video: ffmpeg is not on the PATH, so the video is a GIF: {}",
                writer.path().display()
            );
        }
        Ok(Recorder {
            renderer,
            writer,
            stride,
            error: None,
        })
    }

    /// Offers the system at control step `step`: drawn if the step is a multiple of the
    /// stride. A failure is kept for [`Recorder::finish`] and stops the recording (the run
    /// goes on).
    pub fn offer(&mut self, step: usize, model: &Model, data: &Data) {
        if self.error.is_some() || step % self.stride != 0 {
            return;
        }
        let result = self
            .renderer
            .render(model, data)
            .map_err(anyhow::Error::from)
            .and_then(|rgb| self.writer.push(rgb).map_err(anyhow::Error::from));
        if let Err(e) = result {
            self.error = Some(e);
        }
    }

    /// Draws a saved state as the next frame, whatever the stride (a plan's states).
    ///
    /// Errors: the renderer's or the writer's.
    pub fn push_state(&mut self, model: &Model, state: &crate::sim::State) -> Result<()> {
        let rgb = self.renderer.render_state(model, state)?;
        self.writer.push(rgb)?;
        Ok(())
    }

    /// The frame stride (control steps per frame).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Completes the video and prints `video: <path> (<frames> frames at <fps> fps)`.
    ///
    /// Errors: a failure kept by [`Recorder::offer`], the writer's.
    pub fn finish(self) -> Result<Video> {
        if let Some(e) = self.error {
            return Err(e.context(format!("recording {}", self.writer.path().display())));
        }
        let video = self.writer.finish()?;
        println!(
            "video: {} ({} frames at {:.1} fps)",
            video.path.display(),
            video.frames,
            video.fps
        );
        Ok(video)
    }
}

/// The duration of `task`'s control step (seconds): its model's timestep × frame skip.
pub fn control_dt<T: crate::task::Task>(task: &T) -> f64 {
    task.model().timestep() * task.frame_skip() as f64
}

/// Records the first evaluation episode of a run seeded `seed` (the same start as episode 0
/// of [`crate::learn::evaluate::evaluate`]) with `policy`'s deterministic actions into
/// `recorder` (made by [`Recorder::start`] before the work, so that a bad camera fails
/// early); prints the video line and `video_episode_return:` / `video_episode_success:`.
///
/// Errors: the episode's (reset, policy, simulator), the recorder's.
pub fn record_evaluation_episode<T: crate::task::Task, P: crate::env::Policy>(
    recorder: Recorder,
    task: &T,
    policy: &mut P,
    seed: u64,
) -> Result<Video> {
    let episode_seed = crate::env::episode_seed(crate::learn::evaluate::evaluation_seed(seed), 0);
    record_episode(recorder, task, policy, episode_seed)
}

/// Records one episode of `task` in condition 0, reset with `episode_seed` (episode 0 of a
/// run seeded s has [`crate::env::episode_seed`]`(s, 0)`), with `policy`'s deterministic
/// actions; prints as [`record_evaluation_episode`].
///
/// Errors: the episode's (reset, policy, simulator), the recorder's.
pub fn record_episode<T: crate::task::Task, P: crate::env::Policy>(
    mut recorder: Recorder,
    task: &T,
    policy: &mut P,
    episode_seed: u64,
) -> Result<Video> {
    let mut env = crate::env::TaskEnv::new(task.clone())?;
    let mut quiet = crate::control::mpc::Disturbances::new(0, 0, task.model().nv(), 0.0, 0.0);
    let run = crate::learn::mpc::run_disturbed(
        &mut env,
        policy,
        episode_seed,
        0,
        &mut quiet,
        |step, model, data| {
            recorder.offer(step, model, data);
            std::ops::ControlFlow::Continue(())
        },
    )?;
    let video = recorder.finish()?;
    println!("video_episode_return: {:.4}", run.episode_return);
    println!("video_episode_success: {}", u8::from(run.success));
    Ok(video)
}
