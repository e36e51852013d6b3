fn main() {
    println!("see src/bin");
}
