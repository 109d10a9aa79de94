fn main() {
    println!("sbw");
}
