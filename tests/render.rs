//! Offscreen rendering: a known scene has the expected colours at known pixels; a video has
//! the requested number of frames; bad settings are errors naming the value.

mod common;

use apprentice::sim::render::{Camera, RenderError, RenderSettings, Renderer};
use apprentice::sim::{Data, Model};

/// A red box on a grey floor, seen from straight above by a fixed camera; full ambient light
/// and no headlight, so that colours are the materials' own.
const SCENE: &str = r#"
<mujoco>
  <visual>
    <headlight ambient="0 0 0" diffuse="0 0 0" specular="0 0 0"/>
    <quality shadowsize="0"/>
  </visual>
  <asset>
    <material name="grey" rgba="0.5 0.5 0.5 1" emission="1" specular="0" shininess="0" reflectance="0"/>
    <material name="red" rgba="1 0 0 1" emission="1" specular="0" shininess="0"/>
  </asset>
  <worldbody>
    <camera name="top" pos="0 0 3" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <geom type="plane" size="5 5 0.1" material="grey"/>
    <body pos="0 0 0.2">
      <freejoint/>
      <geom type="box" size="0.3 0.3 0.2" material="red"/>
    </body>
  </worldbody>
</mujoco>"#;

fn pixel(rgb: &[u8], width: usize, x: usize, y: usize) -> [u8; 3] {
    let i = (y * width + x) * 3;
    [rgb[i], rgb[i + 1], rgb[i + 2]]
}

#[test]
fn a_red_box_on_a_grey_floor_from_above() {
    let model = Model::from_xml_str(SCENE).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.forward(&model).unwrap();
    let settings = RenderSettings {
        width: 64,
        height: 48,
        camera: Camera::Named("top".into()),
        effects: false,
    };
    let mut renderer = Renderer::new(&model, &settings).unwrap();
    let rgb = renderer.render(&model, &data).unwrap().to_vec();
    assert_eq!(rgb.len(), 64 * 48 * 3);
    let centre = pixel(&rgb, 64, 32, 24);
    let corner = pixel(&rgb, 64, 2, 2);
    eprintln!("centre {centre:?}, corner {corner:?}");
    assert!(
        centre[0] > 200 && centre[1] < 40 && centre[2] < 40,
        "the box is red: {centre:?}"
    );
    let spread = corner.iter().max().unwrap() - corner.iter().min().unwrap();
    assert!(
        spread < 12 && (90..=170).contains(&corner[0]),
        "the floor is grey: {corner:?}"
    );
    // Move the box out of sight: the centre turns grey.
    data.qpos_mut()[0] = 4.0;
    data.forward(&model).unwrap();
    let moved = pixel(renderer.render(&model, &data).unwrap(), 64, 32, 24);
    assert!(
        moved[0] < 180 && moved[0].abs_diff(moved[1]) < 12,
        "the box moved away: {moved:?}"
    );
}

#[test]
fn bad_settings_are_errors_naming_the_value() {
    let model = Model::from_xml_str(SCENE).unwrap();
    let e = Renderer::new(
        &model,
        &RenderSettings {
            camera: Camera::Named("side".into()),
            ..RenderSettings::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, RenderError::UnknownCamera { .. }), "{e}");
    assert!(
        e.to_string().contains("side") && e.to_string().contains("top"),
        "{e}"
    );
    let e = Renderer::new(
        &model,
        &RenderSettings {
            width: 0,
            ..RenderSettings::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("0×240"), "{e}");
}

fn gif_frames(path: &std::path::Path) -> (usize, u16, u16) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap();
    let (w, h) = (decoder.width(), decoder.height());
    let mut frames = 0;
    while decoder.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    (frames, w, h)
}

#[test]
fn a_video_has_the_requested_number_of_frames() {
    use apprentice::io::video::{VideoFormat, VideoWriter, ffmpeg_available};
    let dir = std::env::temp_dir().join(format!("apprentice-video-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let model = Model::from_xml_str(SCENE).unwrap();
    let mut data = Data::new(&model).unwrap();
    let mut renderer = Renderer::new(
        &model,
        &RenderSettings {
            width: 48,
            height: 32,
            ..RenderSettings::default()
        },
    )
    .unwrap();
    let path = dir.join("clip.gif");
    let mut video = VideoWriter::create(&path, 48, 32, 25.0).unwrap();
    for _ in 0..7 {
        data.step(&model).unwrap();
        video.push(renderer.render(&model, &data).unwrap()).unwrap();
    }
    let e = video.push(&[0; 10]).unwrap_err();
    assert!(e.to_string().contains("10 bytes"), "{e}");
    let done = video.finish().unwrap();
    assert_eq!(
        (done.frames, done.format, done.fps),
        (7, VideoFormat::Gif, 25.0)
    );
    assert_eq!(gif_frames(&path), (7, 48, 32));
    // Only the finished file is left: no temporary beside it.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("clip.gif")]);

    // An MP4 needs ffmpeg; without it the video is a GIF beside the requested name.
    let mp4 = dir.join("clip.mp4");
    let mut video = VideoWriter::create(&mp4, 48, 32, 30.0).unwrap();
    for _ in 0..5 {
        video.push(renderer.render(&model, &data).unwrap()).unwrap();
    }
    let done = video.finish().unwrap();
    if ffmpeg_available() {
        assert_eq!(
            (done.format, done.path.as_path()),
            (VideoFormat::Mp4, mp4.as_path())
        );
        assert!(std::fs::metadata(&mp4).unwrap().len() > 0);
    } else {
        assert_eq!(done.format, VideoFormat::Gif);
        assert_eq!(gif_frames(&dir.join("clip.gif")).0, 5);
    }
    assert!(VideoWriter::create(&dir.join("x.gif"), 48, 32, f64::NAN).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `pendulum plan --video`: a frame every round(control rate / fps) plan states.
#[test]
fn plan_video_has_a_frame_per_stride_of_the_plan() {
    let dir = std::env::temp_dir().join(format!("apprentice-plan-video-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let video = dir.join("plan.gif");
    let out = dir.join("run");
    common::run_pendulum(&[
        "pendulum",
        "plan",
        "--iterations",
        "2",
        "--video",
        video.to_str().unwrap(),
        "--fps",
        "25",
        "--video-size",
        "64x48",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let trajectory: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trajectory.json")).unwrap())
            .unwrap();
    let states = trajectory["qpos"].as_array().unwrap().len();
    // The pendulum's control step is 0.01 s: 25 fps is a frame every 4 states.
    assert_eq!(gif_frames(&video), (states.div_ceil(4), 64, 48));
    // A camera the model does not have fails before any planning.
    let e = common::run_pendulum(&[
        "pendulum",
        "plan",
        "--video",
        video.to_str().unwrap(),
        "--camera",
        "overhead",
        "--overwrite",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("overhead"), "{e:#}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Without EGL (`APPRENTICE_LIBEGL` naming a library that does not exist), `--video` fails
/// before the work with a message that says what to install.
#[test]
fn no_egl_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("apprentice-no-egl-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pendulum"))
        .args(["plan", "--video"])
        .arg(dir.join("v.gif"))
        .arg("--out")
        .arg(dir.join("run"))
        .env("APPRENTICE_LIBEGL", "/nonexistent/libEGL.so.1")
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("no EGL library could be loaded"),
        "{stderr}"
    );
    assert!(stderr.contains("libegl1"), "{stderr}");
    assert!(
        !dir.join("run/summary.json").exists(),
        "nothing was planned"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
