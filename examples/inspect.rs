//! Prints a model's sizes and the world positions of its sites at qpos0 (or a keyframe).
//!
//! `cargo run --example inspect -- models/peg3d.xml [keyframe]`
use apprentice::sim::{Data, Model, ObjectKind};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .unwrap_or_else(|| "models/pendulum.xml".to_string());
    let model = Model::from_xml_path(&path)?;
    let mut data = Data::new(&model)?;
    if let Some(key) = args.next() {
        data.reset_to_keyframe(&model, key.parse()?)?;
    }
    data.forward(&model)?;
    println!("{model:?}");
    println!("{:?}", model.sizes());
    for i in 0..model.sizes().nsite {
        let name = model.name(ObjectKind::Site, i).unwrap_or("?");
        println!("site {name}: {:?}", data.site_pos(i)?);
    }
    println!("ncon {}", data.ncon());
    Ok(())
}
