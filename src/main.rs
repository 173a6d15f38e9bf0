fn main(){ let _ = wgpu::Instance::default(); let _: toml::Table = toml::from_str("").unwrap(); }
