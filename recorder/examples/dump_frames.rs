fn main() {
    use std::io::Write;
    let mut f = std::fs::File::create("/tmp/frames.bin").unwrap();
    let spec = recorder::sample::SampleSpec { duration: Some(pipeline::TimeNs::from_millis(500)), ..Default::default() };
    for e in recorder::sample::SampleStream::new(spec) {
        if let pipeline::Message::CameraFrame(fr) = e.message { f.write_all(&fr.data).unwrap(); }
    }
}
