// patina-wgsl default bindings: the albedo table buffer at @group(0) @binding(0). A host that
// wants other binding numbers leaves this file out and defines `patina_table` itself; with
// naga_oil, it registers its own module under this import path in this one's place.

#define_import_path patina::bindings

@group(0) @binding(0) var<storage, read> patina_tables: array<f32>;

fn patina_table(i: u32) -> f32 {
    return patina_tables[i];
}
