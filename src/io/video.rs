//! Videos of rendered frames: MP4 (H.264) through `ffmpeg` when it is on the PATH, an
//! animated GIF (the `gif` crate) otherwise or when the file name ends in `.gif`.
//!
//! Frames are RGB, 3 bytes a pixel, rows top-down (as [`crate::sim::render::Renderer`] returns
//! them). The video is written to a temporary file beside the target and renamed into place
//! by [`VideoWriter::finish`], so a run directory never holds half a video; a writer dropped
//! without `finish` removes its temporary file.
//!
//! GIF stores frame delays in hundredths of a second, so its frame rate is 100 / round(100 /
//! fps) (30 fps plays at 33.3).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use super::run_dir::{commit_temp, temp_path};

/// What can go wrong when writing a video.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// A file could not be written.
    #[error("writing the video {path}: {message}")]
    Io {
        /// The video's path.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// ffmpeg failed.
    #[error("ffmpeg failed writing {path}: {message}")]
    Ffmpeg {
        /// The video's path.
        path: PathBuf,
        /// ffmpeg's exit status and the end of its output.
        message: String,
    },
    /// A frame of the wrong size.
    #[error("a frame of {got} bytes, the video is {width}×{height} RGB ({} bytes)", width * height * 3)]
    FrameSize {
        /// Video width (pixels).
        width: usize,
        /// Video height (pixels).
        height: usize,
        /// The frame's length in bytes.
        got: usize,
    },
    /// Bad settings.
    #[error("video settings: {0}")]
    Settings(String),
}

/// The container a [`VideoWriter`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoFormat {
    /// MP4 with H.264 (yuv420p), through ffmpeg.
    Mp4,
    /// Animated GIF (256 colours per frame, NeuQuant quantization).
    Gif,
}

enum Sink {
    Ffmpeg { child: Child, stdin: ChildStdin },
    Gif(Box<gif::Encoder<std::io::BufWriter<std::fs::File>>>),
}

/// A video being written; [`VideoWriter::finish`] completes it.
pub struct VideoWriter {
    sink: Option<Sink>,
    path: PathBuf,
    tmp: PathBuf,
    format: VideoFormat,
    width: usize,
    height: usize,
    fps: f64,
    frames: usize,
}

impl std::fmt::Debug for VideoWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoWriter")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

/// A finished video.
#[derive(Debug, Clone, PartialEq)]
pub struct Video {
    /// Where it was written (the requested path, or with `.gif` if ffmpeg was missing).
    pub path: PathBuf,
    /// Its container.
    pub format: VideoFormat,
    /// Frames written.
    pub frames: usize,
    /// Frames per second as played.
    pub fps: f64,
}

/// Whether `ffmpeg` runs (`ffmpeg -version` succeeds).
pub fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

impl VideoWriter {
    /// Starts a width × height video at `fps` frames per second at `path`: a `.gif` name
    /// is a GIF; any other is MP4 through ffmpeg, or, if ffmpeg is not on the PATH, a GIF at
    /// the same path with the extension `.gif` (see [`VideoWriter::path`]).
    ///
    /// Errors: [`VideoError::Settings`] for an odd size with MP4 (H.264 needs even sides), a
    /// side over 65535 or under 1, fps outside (0, 1000]; [`VideoError::Io`] if the file
    /// cannot be created; [`VideoError::Ffmpeg`] if ffmpeg cannot be started.
    pub fn create(
        path: &Path,
        width: usize,
        height: usize,
        fps: f64,
    ) -> Result<VideoWriter, VideoError> {
        if !(fps > 0.0 && fps <= 1000.0) {
            return Err(VideoError::Settings(format!(
                "fps {fps} (expected more than 0, at most 1000)"
            )));
        }
        if width == 0 || height == 0 || width > 65535 || height > 65535 {
            return Err(VideoError::Settings(format!(
                "size {width}×{height} (each side 1 to 65535)"
            )));
        }
        let wants_gif = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("gif"));
        let (format, path) = if wants_gif {
            (VideoFormat::Gif, path.to_path_buf())
        } else if ffmpeg_available() {
            (VideoFormat::Mp4, path.to_path_buf())
        } else {
            (VideoFormat::Gif, path.with_extension("gif"))
        };
        if format == VideoFormat::Mp4 && (width % 2 == 1 || height % 2 == 1) {
            return Err(VideoError::Settings(format!(
                "size {width}×{height}: MP4 (H.264, yuv420p) needs even sides"
            )));
        }
        let io = |e: std::io::Error| VideoError::Io {
            path: path.clone(),
            message: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let tmp = temp_path(&path);
        let sink = match format {
            VideoFormat::Mp4 => {
                let mut child = Command::new("ffmpeg")
                    .args(["-loglevel", "error", "-y", "-f", "rawvideo"])
                    .args(["-pixel_format", "rgb24", "-video_size"])
                    .arg(format!("{width}x{height}"))
                    .arg("-framerate")
                    .arg(format!("{fps}"))
                    .args(["-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
                    .args(["-f", "mp4"])
                    .arg(&tmp)
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .map_err(|e| VideoError::Ffmpeg {
                        path: path.clone(),
                        message: e.to_string(),
                    })?;
                let stdin = child.stdin.take().ok_or_else(|| VideoError::Ffmpeg {
                    path: path.clone(),
                    message: "no stdin".into(),
                })?;
                Sink::Ffmpeg { child, stdin }
            }
            VideoFormat::Gif => {
                let file = std::fs::File::create(&tmp).map_err(io)?;
                let mut encoder = gif::Encoder::new(
                    std::io::BufWriter::new(file),
                    width as u16,
                    height as u16,
                    &[],
                )
                .map_err(|e| VideoError::Io {
                    path: path.clone(),
                    message: e.to_string(),
                })?;
                encoder
                    .set_repeat(gif::Repeat::Infinite)
                    .map_err(|e| VideoError::Io {
                        path: path.clone(),
                        message: e.to_string(),
                    })?;
                Sink::Gif(Box::new(encoder))
            }
        };
        let fps = match format {
            VideoFormat::Mp4 => fps,
            VideoFormat::Gif => 100.0 / gif_delay(fps) as f64,
        };
        Ok(VideoWriter {
            sink: Some(sink),
            path,
            tmp,
            format,
            width,
            height,
            fps,
            frames: 0,
        })
    }

    /// The path the video will have once finished.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The container being written.
    pub fn format(&self) -> VideoFormat {
        self.format
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends a frame (width × height × 3 bytes, RGB, rows top-down).
    ///
    /// Errors: [`VideoError::FrameSize`]; [`VideoError::Io`] / [`VideoError::Ffmpeg`] if the
    /// write fails (ffmpeg exited).
    pub fn push(&mut self, rgb: &[u8]) -> Result<(), VideoError> {
        if rgb.len() != self.width * self.height * 3 {
            return Err(VideoError::FrameSize {
                width: self.width,
                height: self.height,
                got: rgb.len(),
            });
        }
        let path = self.path.clone();
        match self.sink.as_mut() {
            Some(Sink::Ffmpeg { stdin, .. }) => {
                stdin.write_all(rgb).map_err(|e| VideoError::Ffmpeg {
                    path,
                    message: e.to_string(),
                })?
            }
            Some(Sink::Gif(encoder)) => {
                let mut frame =
                    gif::Frame::from_rgb_speed(self.width as u16, self.height as u16, rgb, 10);
                frame.delay = gif_delay(self.fps);
                encoder.write_frame(&frame).map_err(|e| VideoError::Io {
                    path,
                    message: e.to_string(),
                })?;
            }
            None => unreachable!("the sink lives until finish"),
        }
        self.frames += 1;
        Ok(())
    }

    /// Completes the video (waits for ffmpeg, flushes the GIF), syncs it and renames it into
    /// place.
    ///
    /// Errors: [`VideoError::Ffmpeg`] if ffmpeg exits with an error, [`VideoError::Io`].
    pub fn finish(mut self) -> Result<Video, VideoError> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |e: std::io::Error| VideoError::Io {
                path,
                message: e.to_string(),
            }
        };
        match self.sink.take() {
            Some(Sink::Ffmpeg { child, stdin }) => {
                drop(stdin);
                let output = child.wait_with_output().map_err(io(&self.path))?;
                if !output.status.success() {
                    let text = String::from_utf8_lossy(&output.stderr);
                    let tail: String = text.lines().rev().take(5).collect::<Vec<_>>().join(" / ");
                    let _ = std::fs::remove_file(&self.tmp);
                    return Err(VideoError::Ffmpeg {
                        path: self.path.clone(),
                        message: format!("{}: {tail}", output.status),
                    });
                }
            }
            Some(Sink::Gif(encoder)) => {
                let writer = encoder.into_inner().map_err(|e| VideoError::Io {
                    path: self.path.clone(),
                    message: e.to_string(),
                })?;
                let file = writer
                    .into_inner()
                    .map_err(|e| io(&self.path)(e.into_error()))?;
                file.sync_all().map_err(io(&self.path))?;
            }
            None => {}
        }
        commit_temp(&self.tmp, &self.path).map_err(io(&self.path))?;
        Ok(Video {
            path: self.path.clone(),
            format: self.format,
            frames: self.frames,
            fps: self.fps,
        })
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if let Some(sink) = self.sink.take() {
            if let Sink::Ffmpeg { mut child, stdin } = sink {
                drop(stdin);
                let _ = child.wait();
            }
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// GIF delay (hundredths of a second) of a frame at `fps`: at least 2 (browsers play a
/// delay under 2 as 10).
fn gif_delay(fps: f64) -> u16 {
    (100.0 / fps).round().clamp(2.0, 65535.0) as u16
}
