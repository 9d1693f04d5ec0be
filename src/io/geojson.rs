//! GeoJSON
