fn main() {
    let t = std::time::Instant::now();
    let d = dfn_train::data::load(&dfn_train::data::data_dir(), &Default::default()).unwrap();
    println!("loaded {} clips in {:?}", d.clips.len(), t.elapsed());
    println!("offsets {:?}", d.skeleton.offsets);
    for c in &d.clips {
        let h: Vec<f32> = c.hips.iter().map(|p| p[1]).collect();
        let mn = h.iter().cloned().fold(f32::INFINITY, f32::min);
        let mx = h.iter().cloned().fold(0.0, f32::max);
        // lowest joint y mean
        let j = 24;
        let low: f32 = (0..c.frames()).map(|f| (0..j).map(|k| c.world[f*j+k][1]).fold(f32::INFINITY, f32::min)).sum::<f32>() / c.frames() as f32;
        println!("{:8} {:8} {:12} frames {:5} trim {:3} held {} hips y {:.2}..{:.2} lowest {:.3}", c.family, c.class, c.name, c.frames(), c.trimmed, c.held_out, mn, mx, low);
    }
    println!("mean {:?}", &d.mean[72..]);
    println!("std {:?}", &d.std[72..]);
}
