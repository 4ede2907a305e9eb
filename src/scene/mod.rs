//! RAY scene files: parsing ([`format`]), OBJ meshes ([`obj`]) and the built [`Scene`].

pub mod obj;
