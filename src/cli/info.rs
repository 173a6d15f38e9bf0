//! `crater info`: the adapters and their limits.

use crater::{gpu, Error};

pub fn run() -> anyhow::Result<()> {
    cmd_info()
}

fn cmd_info() -> anyhow::Result<()> {
    let instance = gpu::new_instance();
    let adapters = gpu::list_adapters(&instance);
    if adapters.is_empty() {
        return Err(Error::NoAdapter { detail: String::new() }.into());
    }
    for (k, a) in adapters.iter().enumerate() {
        let info = a.get_info();
        let l = a.limits();
        let f = a.features();
        println!("{}{}", if k == 0 { "* " } else { "  " }, gpu::describe(&info));
        println!("    driver: {} {}", info.driver, info.driver_info);
        println!(
            "    max storage buffer binding: {}",
            crater::sim::plan::human_bytes(l.max_storage_buffer_binding_size)
        );
        println!("    max buffer size: {}", crater::sim::plan::human_bytes(l.max_buffer_size));
        println!("    storage buffers per stage: {}", l.max_storage_buffers_per_shader_stage);
        println!("    workgroups per dimension: {}", l.max_compute_workgroups_per_dimension);
        println!("    invocations per workgroup: {}", l.max_compute_invocations_per_workgroup);
        println!(
            "    f64: {}  subgroups: {}  timestamps: {}",
            f.contains(wgpu::Features::SHADER_F64),
            f.contains(wgpu::Features::SUBGROUP),
            f.contains(wgpu::Features::TIMESTAMP_QUERY)
        );
    }
    println!("(* = the adapter runs use; WGPU_BACKEND and WGPU_ADAPTER_NAME select another)");
    Ok(())
}
